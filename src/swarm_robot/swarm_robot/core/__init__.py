"""ROS-free core of swarm_robot: no rclpy or swarm_msgs import anywhere below here."""
