"""robot_node: one robot of the swarm (swarm_robot.core.robot.Robot under a thin ROS shell).

Every control period (sim time) the robot runs its random walk on its latest ToF ranges,
publishes wheel commands, and, after each sample window, turns the window's accelerometer
samples into an observation, updates its Beta belief and decision, and broadcasts its opinion.
Broadcasts it hears are filtered for duplicates (per-sender seq), put through its drop model
and integrated. Malformed input is logged (throttled), counted in RobotState.malformed_inputs
and otherwise ignored: the node does not die of it.

Run one per robot, in the robot's namespace:
    ros2 run swarm_robot robot_node --ros-args -r __ns:=/robot_1 -p robot_id:=1 \
        --params-file params.yaml

Subscriptions (relative to the namespace, e.g. /robot_1/...):
    accel (swarm_msgs/AccelChunk, best-effort, depth 100): raw IMU samples, m/s^2.
    tof/center, tof/left, tof/right (sensor_msgs/Range, sensor QoS): ToF at 0, +25, -25 deg, m.
    /swarm/broadcast (swarm_msgs/Opinion, best-effort): every robot's opinions.
    /clock (rosgraph_msgs/Clock): sim time (use_sim_time defaults to true), through rclpy's
        TimeSource; the control period is counted on its updates.
Publications:
    cmd_vel (geometry_msgs/Twist, best-effort, depth 1): linear.x m/s, angular.z rad/s.
    state (swarm_msgs/RobotState, reliable): after every change, and every state_period_s.
    /swarm/broadcast (swarm_msgs/Opinion, best-effort): one opinion after each observation.
Parameters (read-only; ranges are enforced):
    robot_id (int, 1..65535, required): this robot's id.
    preset (string, 'paper' | 'rugbotsim', default 'paper'): defaults for everything below.
    seed (int, default 0): trial seed; the robot draws from the streams robot robot_id - 1 of
        trial 0 of this seed has in the batch engine (swarm_robot.core.rng seed layout).
    drop_prob (double, [0, 1], default 0.0): probability that a received opinion is dropped.
    control_period_s (double, default 0.05): control period, s of sim time.
    state_period_s (double, default 1.0): RobotState heartbeat period, s of sim time.
    every parameter of swarm_robot.core.params (docs/algorithm.md): strategy, eta, k,
        gamma0_ms, gamma_ms, tau_ms, theta_c_mm, pause_ms, run_clamp, run_min_s, run_max_s,
        ca_in_tau, speed_mps, turn_rate_rad_s, turn_in_tau, tau_reset_on_turn, theta_o, p_c,
        alpha0, beta0, theta_o_counts_received, decide_on_own_sample_only, soft_revises,
        theta_e, hp_a1, hp_a2, hp_a3, rate_hz, window_s, policy, depth, read_per.
"""

from __future__ import annotations

import math
import sys

from geometry_msgs.msg import Twist
import numpy as np
from rcl_interfaces.msg import ParameterType
from rclpy.clock import ClockChange, JumpThreshold
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import Range

from swarm_msgs.msg import AccelChunk, Opinion, RobotState
from swarm_robot import qos
from swarm_robot.core import rng
from swarm_robot.core.params import config_from_dict, config_to_dict, param_specs, preset, PRESETS
from swarm_robot.core.rng import child_seed, Streams
from swarm_robot.core.robot import Robot, warm_up
from swarm_robot.node_utils import descriptor, plain, run_node

TOF_TOPICS = ('tof/center', 'tof/left', 'tof/right')
MAX_DT_S = 1.0  # longest control step taken at once, s (longer gaps: the sim stalled)


def robot_generators(seed: int, robot_index: int) -> dict:
    """Generators of robot ``robot_index`` (0-based) of trial 0 of ``seed``, by kind.

    The batch engine's layout (swarm_robot.core.rng): the walk stream (which the batch engine's
    robots also draw their messages from) and the radio stream.
    """
    return {name: np.random.default_rng(child_seed(seed, 0, kind, robot_index))
            for name, kind in (('walk', rng.WALK), ('radio', rng.RADIO))}


class RobotNode(Node):

    def __init__(self, **kwargs):
        kwargs.setdefault('parameter_overrides', [])
        if not any(p.name == 'use_sim_time' for p in kwargs['parameter_overrides']):
            kwargs['parameter_overrides'].append(Parameter('use_sim_time', value=True))
        super().__init__('robot_node', **kwargs)
        P = ParameterType
        self.declare_parameter('robot_id', 0, plain(
            'robot_id', P.PARAMETER_INTEGER, "this robot's id (required)", 0, 65535))
        self.declare_parameter('preset', 'paper', plain(
            'preset', P.PARAMETER_STRING, 'parameter preset: ' + ', '.join(PRESETS)))
        self.declare_parameter('seed', 0, plain(
            'seed', P.PARAMETER_INTEGER, 'trial seed', 0, 2**62))
        self.declare_parameter('drop_prob', 0.0, plain(
            'drop_prob', P.PARAMETER_DOUBLE, 'received opinions dropped, probability', 0, 1))
        self.declare_parameter('control_period_s', 0.05, plain(
            'control_period_s', P.PARAMETER_DOUBLE, 'control period, s', 0.001, 10.0))
        self.declare_parameter('state_period_s', 1.0, plain(
            'state_period_s', P.PARAMETER_DOUBLE, 'RobotState heartbeat period, s', 0.01, 3600))
        g = lambda name: self.get_parameter(name).value  # noqa: E731
        self.robot_id = int(g('robot_id'))
        if self.robot_id < 1:
            raise ValueError('robot_id=0 is not allowed: give -p robot_id:=<1..65535>')
        base = preset(g('preset'))
        defaults = config_to_dict(base)
        values = {}
        for name, spec in param_specs().items():
            self.declare_parameter(name, defaults[name], descriptor(spec))
            values[name] = self.get_parameter(name).value
        self.cfg = config_from_dict(values, base)  # validates every value, names the bad one

        # load every compiled kernel now (from numba's cache), not at the first sample or the
        # first message, where it would hold up a lock-step sim
        warm_up()
        gens = robot_generators(int(g('seed')), self.robot_id - 1)
        # one stream for the walk and the messages, as the batch engine's robots have
        walk = Streams([gens['walk']])
        self.robot = Robot(self.robot_id, self.cfg, walk, walk, gens['radio'],
                           drop_prob=g('drop_prob'))
        self.period = float(g('control_period_s'))
        self.state_period = float(g('state_period_s'))

        self.cmd_pub = self.create_publisher(Twist, 'cmd_vel', qos.COMMAND)
        self.state_pub = self.create_publisher(RobotState, 'state', qos.STATE)
        self.opinion_pub = self.create_publisher(Opinion, '/swarm/broadcast', qos.BROADCAST)
        self.create_subscription(AccelChunk, 'accel', self._on_accel, qos.ACCEL)
        for i, topic in enumerate(TOF_TOPICS):
            self.create_subscription(Range, topic, lambda m, i=i: self._on_tof(i, m), qos.SENSOR)
        self.create_subscription(Opinion, '/swarm/broadcast', self._on_opinion, qos.BROADCAST)
        self._last_tick = None
        self._last_state = -math.inf
        if self.get_parameter('use_sim_time').value:
            # on sim time the control period is counted on the clock's own updates (a jump
            # callback of the node's clock, run by the /clock subscription rclpy's TimeSource
            # already has): every clock message is looked at, so a step of a lock-step sim is
            # never skipped (rclpy's sim-time timers were seen to miss a period now and then),
            # and the robot does not take each /clock twice
            self._next_tick = None
            self._jump = self.get_clock().create_jump_callback(
                JumpThreshold(min_forward=Duration(nanoseconds=1), min_backward=None,
                              on_clock_change=False),
                post_callback=self._on_time_jump)
        else:
            self.timer = self.create_timer(self.period, self._tick)
        self.get_logger().info(
            f'robot {self.robot_id}: strategy={self.cfg.strategy.strategy} '
            f'preset={g("preset")} seed={g("seed")} drop_prob={g("drop_prob")}')

    def now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    # callbacks: convert, hand to the core, count what is rejected ------------------------

    def _reject(self, what: str):
        self.robot.counters.malformed_inputs += 1
        self.get_logger().warning(f'rejected {what}', throttle_duration_sec=5.0)

    def _on_accel(self, msg: AccelChunk):
        if msg.robot_id != self.robot_id:
            return self._reject(f'accel chunk for robot {msg.robot_id}')
        t0 = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        ok = self.robot.on_accel(t0, msg.sample_rate_hz, np.asarray(msg.ax),
                                 np.asarray(msg.ay), np.asarray(msg.az), seq=msg.seq)
        if not ok:
            self.get_logger().warning('rejected a malformed or out-of-order accel chunk',
                                      throttle_duration_sec=5.0)

    def _on_tof(self, index: int, msg: Range):
        if not self.robot.on_tof(index, float(msg.range), float(msg.max_range)):
            self.get_logger().warning(f'rejected a malformed ToF range {msg.range}',
                                      throttle_duration_sec=5.0)

    def _on_opinion(self, msg: Opinion):
        before = self.robot.counters.malformed_inputs
        self.robot.on_opinion(int(msg.sender_id), int(msg.seq), int(msg.value), self.now_s())
        if self.robot.counters.malformed_inputs != before:
            self.get_logger().warning(
                f'rejected a malformed opinion (sender {msg.sender_id}, seq {msg.seq}, '
                f'value {msg.value})', throttle_duration_sec=5.0)

    def _on_time_jump(self, jump):
        if jump.clock_change != ClockChange.ROS_TIME_NO_CHANGE:
            return
        self._on_clock(self.now_s())

    def _on_clock(self, now: float):
        """A new sim time ``now``: tick when a control period is due."""
        if self._next_tick is None:  # the first clock seen: t = 0 starts the count, later
            self._next_tick = now + self.period if now <= 0.0 else now  # times tick at once
            if now <= 0.0:
                return
        if now + 1e-6 < self._next_tick:
            return
        missed = int((now + 1e-6 - self._next_tick) // self.period)
        self._next_tick += (missed + 1) * self.period
        self._tick(now)

    def _tick(self, now: float | None = None):
        now = self.now_s() if now is None else now
        # the sim may advance more than one period between two callbacks when this process
        # falls behind: the walk is timed by the sim time that really passed
        if self._last_tick is None or now <= self._last_tick:
            dt = self.period
        else:
            dt = min(now - self._last_tick, MAX_DT_S)
        self._last_tick = now
        res = self.robot.step(now, dt)
        cmd = Twist()
        cmd.linear.x = res.v
        cmd.angular.z = res.omega
        self.cmd_pub.publish(cmd)
        if res.opinion is not None:
            op = Opinion()
            op.stamp = self.get_clock().now().to_msg()
            op.sender_id = self.robot_id
            op.seq = res.opinion.seq
            op.value = res.opinion.value
            op.kind = res.opinion.kind
            self.opinion_pub.publish(op)
        for t, old, new in res.decision_changes:
            self.get_logger().info(f'decision {old} -> {new} at t={t:.2f} s')
        if res.state_changed or now - self._last_state >= self.state_period:
            self.publish_state(now)

    def publish_state(self, now: float):
        s = self.robot.snapshot()
        msg = RobotState()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = f'robot_{self.robot_id}'
        msg.robot_id = self.robot_id
        for key, value in s.items():
            setattr(msg, key, value)
        self.state_pub.publish(msg)
        self._last_state = now


def main(args=None):
    return run_node('robot_node', RobotNode, args)


if __name__ == '__main__':
    sys.exit(main())
