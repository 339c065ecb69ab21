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

# The accelerometer stream: best-effort like SENSOR, but every chunk is part of a sample window,
# so a reader that falls behind for a moment (a busy machine, a publisher sending from its own
# thread) should find the chunks still queued: 100 chunks are 10 s of samples at 0.1 s a chunk.
ACCEL = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=100,
    reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE)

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

# /clock: the latest time is all that matters (rclcpp's ClockQoS: best-effort, depth 1); a
# reliable /clock costs every step an acknowledgement from each of its many subscribers.
CLOCK = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1,
    reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE)

# Wheel commands: the latest one is held until the next (best-effort, depth 1, as /clock). A
# reliable command costs its publisher an acknowledgement round per step and reader; subscribe
# with this profile (a reliable subscription would match no best-effort publisher).
COMMAND = CLOCK

# Lock-step trials (docs/live-trial.md): a step waits for its ToF and opinions, so they must
# not be lost (a best-effort sample sent as a reader is still matching is dropped): the same
# streams, reliable. Publisher and subscribers of a lock-step trial all use these.
LOCKSTEP_SENSOR = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=10,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
LOCKSTEP_BROADCAST = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=50,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
