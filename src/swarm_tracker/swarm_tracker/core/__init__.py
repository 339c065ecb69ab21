"""ROS-free core of swarm_tracker: no rclpy or swarm_msgs import anywhere below here."""
