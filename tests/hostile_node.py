"""A hostile rclpy node for the fault-injection tests: it joins a running trial's domain and
replays the attacks of issue #15 (docs/reliability.md), then leaves.

    python tests/hostile_node.py --robots N [--lockstep] [--wait-s S]

It waits (up to ``--wait-s`` wall s) until the trial's /clock passes 0.5 s of sim time, sends
every attack once, prints one JSON line naming what it sent and exits 0 (exit 1 if the clock
never started). Run it with the trial's ROS_DOMAIN_ID.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

from geometry_msgs.msg import Twist
import rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from swarm_msgs.msg import Opinion, RobotState, SampleRequest, SampleWindow

RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)
FORGED_SEQ = 2 ** 32 - 1


def _wait(node, until, timeout: float) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
        if until():
            return True
    return until()


def _matched(pub, n: int, node, timeout: float = 10.0) -> None:
    _wait(node, lambda: pub.get_subscription_count() >= n, timeout)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument('--robots', type=int, required=True)
    ap.add_argument('--wait-s', type=float, default=120.0)
    args = ap.parse_args()
    rclpy.init()
    node = rclpy.create_node('hostile')
    now = {'t': 0.0}
    node.create_subscription(Clock, '/clock', lambda m: now.__setitem__(
        't', m.clock.sec + m.clock.nanosec * 1e-9), QoSProfile(
            depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
    if not _wait(node, lambda: now['t'] > 0.5, args.wait_s):
        print(json.dumps({'error': 'the trial clock never started'}))
        return 1
    sent = {}

    # opinions: 50 senders outside the roster (ids 1000-1049), a forged seq, a bad kind/value
    op_pub = node.create_publisher(Opinion, '/swarm/broadcast', RELIABLE)
    _matched(op_pub, args.robots, node)
    forged = []
    for sid in range(1000, 1050):
        forged.append(Opinion(sender_id=sid, seq=1, value=1, kind=Opinion.KIND_SOFT))
    forged.append(Opinion(sender_id=2, seq=FORGED_SEQ, value=1, kind=Opinion.KIND_SOFT))
    forged.append(Opinion(sender_id=2, seq=FORGED_SEQ - 1, value=1, kind=7))
    forged.append(Opinion(sender_id=2, seq=FORGED_SEQ - 2, value=5, kind=Opinion.KIND_SOFT))
    for m in forged:
        m.stamp.sec = int(now['t'])
        op_pub.publish(m)
        _wait(node, lambda: False, 0.01)  # within the readers' depth (50)
    sent['opinions'] = len(forged)

    # sample windows for robot 1 that answer no request, or not as the IMU can
    win_pub = node.create_publisher(SampleWindow, '/robot_1/sample', RELIABLE)
    _matched(win_pub, 1, node)
    for seq, rate, vals in ((10 ** 9, 350.0, [9.81] * 175), (10 ** 7, 1e-30, [9.81] * 175),
                            (10 ** 6, 350.0, [math.nan] * 175)):
        win_pub.publish(SampleWindow(robot_id=1, seq=seq, sample_rate_hz=rate, ax=vals,
                                     ay=vals, az=vals, energy=math.nan))
    sent['windows'] = 3

    # wheel commands the robot cannot make, and a request out of sequence
    cmd_pub = node.create_publisher(Twist, '/robot_1/cmd_vel', RELIABLE)
    _matched(cmd_pub, 1, node)
    # each five times, a moment apart: the sim reads cmd_vel with depth 1, and the robot's own
    # next command may replace one before it is read
    for v in (math.nan, 1e6):
        for _ in range(5):
            t = Twist()
            t.linear.x = v
            cmd_pub.publish(t)
            _wait(node, lambda: False, 0.1)
    req_pub = node.create_publisher(SampleRequest, '/robot_1/sample_request', RELIABLE)
    _matched(req_pub, 1, node)
    req_pub.publish(SampleRequest(robot_id=1, seq=FORGED_SEQ))
    sent['commands'] = 10
    sent['requests'] = 1

    at_sim_s = now['t']
    # a rogue clock far ahead
    clock_pub = node.create_publisher(Clock, '/clock', RELIABLE)
    _matched(clock_pub, args.robots + 1, node)
    # five times, each far from the one before (never a consistent run that would resync), a
    # moment apart: a reader's /clock queue holds one message, the next real one replaces it
    for k in range(1, 6):
        c = Clock()
        c.clock.sec = 100000 * k
        clock_pub.publish(c)
        _wait(node, lambda: False, 0.2)
    sent['clock'] = 5

    # five spoofed states: every robot decided "vibrating" with full confidence
    state_pubs = []
    for rid in range(1, min(args.robots, 5) + 1):
        p = node.create_publisher(RobotState, f'/robot_{rid}/state', RELIABLE)
        _matched(p, 1, node)
        s = RobotState(robot_id=rid, alpha=50.0, beta=1.0, belief=0.0,
                       decision=RobotState.DECISION_VIBRATING, decision_time=now['t'],
                       belief_at_decision=0.0)
        s.header.stamp.sec = int(now['t'])
        p.publish(s)
        state_pubs.append(p)
    sent['states'] = len(state_pubs)

    # let the reliable messages be delivered, then leave (publishers go with the node)
    _wait(node, lambda: False, 1.0)
    print(json.dumps({'sent': sent, 'at_sim_s': at_sim_s}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
