"""QoS profiles of swarm_tracker, named once by intent (STYLE.md 8).

- ``IMAGE``: camera frames in. Best effort (a best-effort subscription matches both reliable and
  best-effort camera publishers), keep only the newest frame: the tracker wants the latest
  image, never a queue of stale ones. camera_node lets it be overridden
  (``qos_overrides.<image_topic>.subscription.reliability:=reliable``), which a large frame
  needs (next item).
- ``IMAGE_OUT``: what a simulated camera (sim_node) publishes frames with. Reliable, keep only
  the newest: a reliable publisher serves best-effort subscribers too, and a reliable
  subscriber gets every frame. With Fast DDS (the only rmw here) best-effort samples larger
  than its 512 KB shared-memory segment are mostly lost on the way (ros2/rmw_fastrtps#739;
  measured here: 1 of 30 1080p mono8 frames at 6 Hz arrived best effort, 30 of 30 reliable),
  so a trial that tracks the simulated camera subscribes reliable.
- ``POSES``: /tracker/poses and /robot_<i>/pose_tracked out. Reliable, keep last 10: a reliable
  publisher serves reliable subscribers (the recorder wants every pose) and best-effort ones
  alike; at camera rate the messages are small.
- ``DIAGNOSTICS``: /tracker/diagnostics. Reliable, keep last 10 (the diagnostics convention).
"""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

IMAGE = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                   reliability=ReliabilityPolicy.BEST_EFFORT,
                   durability=DurabilityPolicy.VOLATILE)

IMAGE_OUT = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)

POSES = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                   reliability=ReliabilityPolicy.RELIABLE,
                   durability=DurabilityPolicy.VOLATILE)

DIAGNOSTICS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
