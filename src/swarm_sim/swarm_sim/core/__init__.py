"""ROS-free core of swarm_sim: no rclpy or swarm_msgs import anywhere below here."""
