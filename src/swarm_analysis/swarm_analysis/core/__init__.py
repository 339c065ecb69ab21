"""ROS-free core of swarm_analysis: no rclpy or swarm_msgs import anywhere below here."""
