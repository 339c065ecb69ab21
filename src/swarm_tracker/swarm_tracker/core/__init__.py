"""ROS-free core of swarm_tracker: no rclpy or swarm_msgs import anywhere below here.

- ``config``: the arena/tracking config (frozen dataclasses, YAML ``config/arena.yaml``).
- ``detection``: ArUco detection with ``cv2.aruco.ArucoDetector`` (whole frame or windows).
- ``calibration``: camera intrinsics / distortion files, point undistortion.
- ``homography``: the floor homography from the corner markers, planes above the floor.
- ``pose``: robot (x, y, yaw) from marker corners, the tile under a robot.
- ``tracking``: continuity (pose age, jump rejection, re-acquisition), rates, health.
- ``pipeline``: ``ArenaTracker.process(frame, t)``, all of the above for one frame.
- ``render``: the synthetic overhead camera (``SyntheticCamera.render(poses, rng)``).
- ``image``: sensor_msgs/Image buffers <-> numpy, without cv_bridge.
"""
