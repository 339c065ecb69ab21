"""robot_node: one robot of the swarm (swarm_robot.core.robot.Robot under a thin ROS shell).

Every control step (sim time) the robot runs its one compiled step (``Robot.step``: sense,
observe, decide, broadcast, receive, walk; the batch engine's step) on its latest inputs and
publishes the wheel command, its opinion after each own observation, and a request for the
sample window of each pause it starts. Every input is checked against what can be true
(``swarm_robot.core.guard`` and ``Robot``'s checks): a rejected one is logged (throttled),
counted by reason in RobotState.rejected_reasons / rejected_counts (their total in
malformed_inputs) and otherwise ignored: the node does not die of it. /clock is taken only
forward and in steps the sim can make (``guard.ClockGuard``: one forged time far ahead is
ignored). Once a wall second the node looks at who publishes on its input topics; a publisher
that is not the trial's (the sim on /clock, sample, tof and /sim/step; robot_node of
/robot_<j> on /swarm/broadcast) is named in the log and counted (reason foreign_publisher).

Free-running, a step is taken on each /clock update a control period after the last. In
lock-step (``lockstep:=true``) a step is taken when the sim's StepSync for it has come and
every input the step needs is in (``Robot.ready``: the step's ToF, the window it senses, every
opinion broadcast before it); the robot then answers with a StepAck. A lock-step robot steps
exactly as its twin in the batch engine (docs/live-trial.md, "Lock-step").

Run one per robot, in the robot's namespace:
    ros2 run swarm_robot robot_node --ros-args -r __ns:=/robot_1 -p robot_id:=1 \
        --params-file params.yaml

Subscriptions (relative to the namespace, e.g. /robot_1/...):
    sample (swarm_msgs/SampleWindow, reliable): sample_source 'request': the window asked for.
    accel (swarm_msgs/AccelChunk, best-effort, depth 100): sample_source 'stream': raw IMU
        samples, m/s^2 (the radio bridge).
    tof/center, tof/left, tof/right (sensor_msgs/Range, sensor QoS; reliable in lock-step):
        ToF at 0, +25, -25 deg, m.
    /swarm/broadcast (swarm_msgs/Opinion, best-effort; reliable in lock-step, where the
        broadcast's losses are the link model's only): every robot's opinions.
    /sim/step (swarm_msgs/StepSync, reliable): lock-step only.
    /clock (rosgraph_msgs/Clock): sim time (use_sim_time defaults to true), through rclpy's
        TimeSource; free-running, the control period is counted on its updates.
Publications:
    cmd_vel (geometry_msgs/Twist, best-effort, depth 1): linear.x m/s, angular.z rad/s.
    sample_request (swarm_msgs/SampleRequest, reliable): sample_source 'request'.
    state (swarm_msgs/RobotState, reliable): after every change, and every state_period_s.
    /swarm/broadcast (swarm_msgs/Opinion, best-effort): one opinion after each observation,
        stamped with the step's sim time.
    /lockstep/ack (swarm_msgs/StepAck, reliable): lock-step only, one per step.
Parameters (read-only; ranges are enforced):
    robot_id (int, 1..n_robots, required): this robot's id.
    n_robots (int, 1..250, default 5): robots in the trial (the opinions' senders).
    preset (string, 'paper' | 'rugbotsim', default 'paper'): defaults for everything below.
    seed (int, default 0): trial seed; the robot draws from the streams robot robot_id - 1 of
        trial 0 of this seed has in the batch engine (swarm_robot.core.rng seed layout).
    drop_prob (double, [0, 1], default 0.0): probability that a broadcast copy is lost (the
        batch engine's link model, the same draws: core.robot.LinkReplay).
    lockstep (bool, default false): step on the sim's StepSync (see above).
    sample_source (string, 'request' | 'stream', default 'request'): windows from the sim on
        request, or cut from an accelerometer stream.
    control_period_s (double, default 0.05): control period, s of sim time (the sim's dt).
    state_period_s (double, default 1.0): RobotState heartbeat period, s of sim time.
    fault (string, 'honest' | 'stuck0' | 'stuck1' | 'silent' | 'liar' | 'fixed0' | 'fixed1',
        default 'honest'): beyond the paper, a faulty robot (docs/studies.md).
    every parameter of swarm_robot.core.params (docs/algorithm.md): strategy, eta, k,
        gamma0_ms, gamma_ms, tau_ms, theta_c_mm, pause_ms, run_clamp, run_min_s, run_max_s,
        ca_in_tau, speed_mps, turn_rate_rad_s, turn_in_tau, tau_reset_on_turn, pause_in_tau,
        theta_o, p_c, alpha0, beta0, theta_o_counts_received, decide_on_own_sample_only,
        soft_revises, accuracy_at, track_tau_s, theta_e, hp_a1, hp_a2, hp_a3, rate_hz,
        window_s, policy, depth, read_per, screen_z, screen_min.
"""

from __future__ import annotations

import math
import sys
import time

from geometry_msgs.msg import Twist
from rclpy.clock import Clock, ClockChange, ClockType, JumpThreshold
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import Range

from swarm_msgs.msg import (
    AccelChunk,
    Opinion,
    RobotState,
    SampleRequest,
    SampleWindow,
    StepAck,
    StepSync,
)
from swarm_robot import qos
from swarm_robot.core.guard import ClockGuard
from swarm_robot.core.params import config_from_dict, config_to_dict, param_specs, preset
from swarm_robot.core.robot import LinkParams, Robot, warm_up
from swarm_robot.node_params import ROBOT_NODE_SPECS
from swarm_robot.node_utils import (
    declare,
    guard_clock,
    IntruderWatch,
    RejectLog,
    run_node,
    to_time,
)

TOF_TOPICS = ('tof/center', 'tof/left', 'tof/right')
MAX_DT_S = 1.0  # longest control step taken at once, s (longer gaps: the sim stalled)


# lock-step: wall s the first step waits, once n_robots readers have matched the broadcast
# writer, for the other readers the graph lists (a dashboard, a recorder)
MATCH_WAIT_S = 10.0


class RobotNode(Node):

    def __init__(self, **kwargs):
        kwargs.setdefault('parameter_overrides', [])
        if not any(p.name == 'use_sim_time' for p in kwargs['parameter_overrides']):
            kwargs['parameter_overrides'].append(Parameter('use_sim_time', value=True))
        super().__init__('robot_node', **kwargs)
        own = declare(self, ROBOT_NODE_SPECS)
        g = own.__getitem__
        self.robot_id = int(g('robot_id'))
        self.lockstep = bool(g('lockstep'))
        n = int(g('n_robots'))
        if not 1 <= self.robot_id <= n:
            raise ValueError(f'robot_id={self.robot_id} is out of range: give -p robot_id:=<1..'
                             f'n_robots={n}>')
        base = preset(g('preset'))
        values = declare(self, param_specs(), config_to_dict(base))
        self.cfg = config_from_dict(values, base)  # checks that involve several values

        # load every compiled kernel now (from numba's cache), not at the first sample or the
        # first message, where it would hold up a lock-step sim
        warm_up()
        self.robot = Robot(self.robot_id, self.cfg, seed=int(g('seed')), n_robots=n,
                           link=LinkParams(drop_prob=float(g('drop_prob'))),
                           sample_source=g('sample_source'), fault=g('fault'))
        self.period = float(g('control_period_s'))
        self.state_period = float(g('state_period_s'))

        self.cmd_pub = self.create_publisher(Twist, 'cmd_vel', qos.COMMAND)
        self.state_pub = self.create_publisher(RobotState, 'state', qos.STATE)
        q_sensor = qos.LOCKSTEP_SENSOR if self.lockstep else qos.SENSOR
        q_broadcast = qos.LOCKSTEP_BROADCAST if self.lockstep else qos.BROADCAST
        self.opinion_pub = self.create_publisher(Opinion, '/swarm/broadcast', q_broadcast)
        if g('sample_source') == 'request':
            self.request_pub = self.create_publisher(SampleRequest, 'sample_request', qos.STATE)
            self.create_subscription(SampleWindow, 'sample', self._on_window, qos.STATE)
        else:
            self.create_subscription(AccelChunk, 'accel', self._on_accel, qos.ACCEL)
        for i, topic in enumerate(TOF_TOPICS):
            self.create_subscription(Range, topic, lambda m, i=i: self._on_tof(i, m), q_sensor)
        self.create_subscription(Opinion, '/swarm/broadcast', self._on_opinion, q_broadcast)
        self._last_tick = None
        self._last_state = -math.inf
        self._sync = None                 # lock-step: (now, {sender: seq}) of the step to take
        if self.lockstep:
            self.ack_pub = self.create_publisher(StepAck, '/lockstep/ack', qos.STATE)
            self.create_subscription(StepSync, '/sim/step', self._on_sync, qos.STATE)
            self._matched = False
            self._match_t0: float | None = None
            # until every robot has matched (a wall-clock timer: no input may come meanwhile)
            self._match_timer = self.create_timer(
                0.05, self._check_matched, clock=Clock(clock_type=ClockType.STEADY_TIME))
        elif self.get_parameter('use_sim_time').value:
            # on sim time the control period is counted on the clock's own updates (a jump
            # callback of the node's clock, run by the /clock subscription rclpy's TimeSource
            # already has): every clock message is looked at, and the robot does not take
            # each /clock twice
            self._next_tick = None
            self._jump = self.get_clock().create_jump_callback(
                JumpThreshold(min_forward=Duration(nanoseconds=1), min_backward=None,
                              on_clock_change=False),
                post_callback=self._on_time_jump)
        else:
            self.timer = self.create_timer(self.period, self._tick)
        self._reject_log = RejectLog(self)
        if self.get_parameter('use_sim_time').value:
            guard_clock(self, ClockGuard(), self._on_bad_clock)
        sources = ('sim_node', 'radio_bridge')
        own = f'/robot_{self.robot_id}/'
        self.watch = IntruderWatch(self, {
            '/clock': sources, '/sim/step': sources,
            own + 'sample': sources, own + 'accel': sources,
            **{own + t: sources for t in TOF_TOPICS},
            '/swarm/broadcast': lambda name, ns: name == 'robot_node' and _robot_ns(ns, n)},
            on_intruder=lambda topic, who: self._reject(
                'foreign_publisher', f'publisher {who} on {topic}: not a node of this trial'))
        self.get_logger().info(
            f'robot {self.robot_id} of {n}: strategy={self.cfg.strategy.strategy} '
            f'eta={self.cfg.strategy.eta:g} preset={g("preset")} seed={g("seed")} '
            f'drop_prob={g("drop_prob")} ' + ('lock-step' if self.lockstep else 'free-running'))

    def now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    # callbacks: convert, hand to the core, count what is rejected ------------------------

    def _reject(self, reason: str, what: str):
        self.robot.counters.reject(reason)
        self._log_rejected(reason, what)

    def _log_rejected(self, reason: str, what: str):
        self._reject_log(reason, what)

    def _rejected_by_core(self, before: int, what: str):
        """Log what the core rejected since its total was ``before``."""
        c = self.robot.counters
        if c.malformed_inputs != before:
            self._log_rejected(c.last_reason, what)

    def _on_bad_clock(self, reason: str, t: float):
        self._reject(reason, f'/clock t={t:.3f} s (the clock is at {self.now_s():.3f} s)')

    def _on_accel(self, msg: AccelChunk):
        if msg.robot_id != self.robot_id:
            return self._reject('wrong_robot', f'accel chunk for robot {msg.robot_id}')
        before = self.robot.counters.malformed_inputs
        t0 = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        self.robot.on_accel(t0, float(msg.sample_rate_hz), msg.ax, msg.ay, msg.az,
                            seq=int(msg.seq), now=self.now_s())
        self._rejected_by_core(before, f'accel chunk {msg.seq} stamped {t0:.3f} s')

    def _on_window(self, msg: SampleWindow):
        if msg.robot_id != self.robot_id:
            return self._reject('wrong_robot', f'sample window for robot {msg.robot_id}')
        before = self.robot.counters.malformed_inputs
        self.robot.on_window(int(msg.seq), msg.ax, msg.ay, msg.az, float(msg.energy),
                             rate_hz=float(msg.sample_rate_hz))
        self._rejected_by_core(before, f'sample window {msg.seq}')
        self._try_step()

    def _on_tof(self, index: int, msg: Range):
        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        if self.lockstep:
            stamp = self._on_grid(stamp)
        before = self.robot.counters.malformed_inputs
        self.robot.on_tof(index, float(msg.range), float(msg.max_range), stamp)
        self._rejected_by_core(before, f'ToF range {msg.range}')
        self._try_step()

    def _on_opinion(self, msg: Opinion):
        before = self.robot.counters.malformed_inputs
        stamp = msg.stamp.sec + msg.stamp.nanosec * 1e-9
        if self.lockstep:
            stamp = self._on_grid(stamp)
        self.robot.on_opinion(int(msg.sender_id), int(msg.seq), int(msg.value), stamp,
                              kind=int(msg.kind), now=self.now_s())
        self._rejected_by_core(before, f'opinion (sender {msg.sender_id}, seq {msg.seq}, '
                               f'value {msg.value}, kind {msg.kind})')
        self._try_step()

    def _on_grid(self, t: float) -> float:
        """A lock-step stamp as the batch engine's time of its step: k dt exactly."""
        return round(t / self.period) * self.period

    # lock-step ------------------------------------------------------------------------------

    def _check_matched(self):
        if self._matched:
            self._match_timer.cancel()
            return
        self._try_step()

    def _on_sync(self, msg: StepSync):
        now = self._on_grid(msg.stamp.sec + msg.stamp.nanosec * 1e-9)
        if self.robot.last_step is not None and now <= self.robot.last_step + 1e-9:
            return self._reject('step_order', f'a StepSync for t={now} s, not after the last '
                                'step')
        self._sync = (now, {i + 1: int(q) for i, q in enumerate(msg.opinions_sent)})
        self._try_step()

    def _try_step(self):
        if self._sync is None:
            return
        now, sent = self._sync
        if not self._matched:
            # an opinion sent before every robot's reader has matched this robot's writer
            # would never reach them (reliable, volatile): the first step waits until the
            # graph lists every robot's reader (/robot_<k>: a count alone lets a dashboard's
            # or recorder's stand in for a robot's listed late) and as many have matched
            infos = self.get_subscriptions_info_by_topic('/swarm/broadcast')
            listed = len(infos)
            spaces = {i.node_namespace for i in infos}
            robots_listed = all(f'/robot_{k}' in spaces
                                for k in range(1, self.robot.n_robots + 1))
            matched = self.opinion_pub.get_subscription_count()
            self._matched = robots_listed and matched >= max(self.robot.n_robots, listed)
            if not self._matched:
                # a reader the graph lists but that never matches (incompatible QoS, a node
                # gone, a stranger on the domain) must not hold the trial for ever: once the
                # robots' count has matched, MATCH_WAIT_S is waited for the rest, then the
                # step is taken and the shortfall named
                if self._match_t0 is None:
                    self._match_t0 = time.monotonic()
                if (not robots_listed or matched < self.robot.n_robots
                        or time.monotonic() - self._match_t0 < MATCH_WAIT_S):
                    return
                self.get_logger().warning(
                    f'/swarm/broadcast: {matched} of the {listed} readers the graph lists '
                    f'matched after {MATCH_WAIT_S:g} s; stepping on (a reader that matches '
                    'later misses the opinions sent before)')
                self._matched = True
        if not self.robot.ready(now, sent):
            return
        self._sync = None
        res = self._step(now, self.period)
        ack = StepAck()
        ack.stamp = to_time(now)
        ack.robot_id = self.robot_id
        ack.v, ack.omega = res.v, res.omega
        ack.opinions_sent = self.robot.counters.msgs_sent
        ack.windows_requested = self.robot.windows_requested
        self.ack_pub.publish(ack)

    # free-running ---------------------------------------------------------------------------

    def _on_time_jump(self, jump):
        if jump.clock_change != ClockChange.ROS_TIME_NO_CHANGE:
            return
        self._on_clock(self.now_s())

    def _on_clock(self, now: float):
        """A new sim time ``now``: tick when a control period is due (t = 0 included)."""
        if self._next_tick is None:
            self._next_tick = now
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
        self._step(now, dt)

    # one step -------------------------------------------------------------------------------

    def _step(self, now: float, dt: float):
        res = self.robot.step(now, dt)
        cmd = Twist()
        cmd.linear.x = res.v
        cmd.angular.z = res.omega
        self.cmd_pub.publish(cmd)
        if res.sample_request is not None:
            req = SampleRequest()
            req.stamp = to_time(now)
            req.robot_id = self.robot_id
            req.seq = res.sample_request.seq
            self.request_pub.publish(req)
        if res.opinion is not None:
            op = Opinion()
            op.stamp = to_time(now)
            op.sender_id = self.robot_id
            op.seq = res.opinion.seq
            op.value = res.opinion.value
            op.kind = res.opinion.kind
            self.opinion_pub.publish(op)
        for t, old, new in res.decision_changes:
            self.get_logger().info(f'decision {old} -> {new} at t={t:.2f} s')
        if res.state_changed or now - self._last_state >= self.state_period:
            self.publish_state(now)
        return res

    def publish_state(self, now: float):
        s = self.robot.snapshot()
        msg = RobotState()
        msg.header.stamp = to_time(now)  # the step's sim time
        msg.header.frame_id = f'robot_{self.robot_id}'
        msg.robot_id = self.robot_id
        for key, value in s.items():
            setattr(msg, key, value)
        self.state_pub.publish(msg)
        self._last_state = now


def _robot_ns(ns: str, n: int) -> bool:
    """Whether ``ns`` is the namespace of a robot 1..n of the trial."""
    head, _, num = ns.rpartition('_')
    return head == '/robot' and num.isdigit() and 1 <= int(num) <= n


def main(args=None):
    return run_node('robot_node', RobotNode, args)


if __name__ == '__main__':
    sys.exit(main())
