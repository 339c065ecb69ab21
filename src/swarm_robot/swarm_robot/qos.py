"""QoS profiles of swarm_robot, named once by intent (STYLE.md 8)."""

from rclpy.qos import (
                       DurabilityPolicy,
                       HistoryPolicy,
                       qos_profile_sensor_data,
                       QoSProfile,
                       ReliabilityPolicy,
)

# Sensor streams (accelerometer chunks, ToF ranges): keep up, drop what is late.
SENSOR = qos_profile_sensor_data

# The swarm broadcast: lossy on purpose, like the nRF24 radio it stands for.
BROADCAST = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=50,
    reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE)

# Robot states, commands and results: every one matters.
STATE = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=50,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)

# Facts fixed for a trial (arena, roster): latched for late joiners.
LATCHED = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
