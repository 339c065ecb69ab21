"""QoS profiles of swarm_tracker, named once by intent (STYLE.md 8).

- ``IMAGE``: camera frames in. Best effort (a best-effort subscription matches both reliable and
  best-effort camera publishers), keep only the newest frame: the tracker wants the latest
  image, never a queue of stale ones.
- ``POSES``: /tracker/poses and /robot_<i>/pose_tracked out. Reliable, keep last 10: a reliable
  publisher serves reliable subscribers (the recorder wants every pose) and best-effort ones
  alike; at camera rate the messages are small.
- ``DIAGNOSTICS``: /tracker/diagnostics. Reliable, keep last 10 (the diagnostics convention).
"""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

IMAGE = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                   reliability=ReliabilityPolicy.BEST_EFFORT,
                   durability=DurabilityPolicy.VOLATILE)

POSES = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                   reliability=ReliabilityPolicy.RELIABLE,
                   durability=DurabilityPolicy.VOLATILE)

DIAGNOSTICS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
