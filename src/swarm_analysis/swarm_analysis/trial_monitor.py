"""trial_monitor: watch the robots' states, end the trial, publish and write its result.

The trial ends when every robot that is still alive has a decision (``all_decided``), when sim
time reaches ``t_end`` (``t_end``), or when /clock stops advancing for ``stall_timeout_s`` of
wall time (``stalled``). A robot whose state stops arriving for ``lost_timeout_s`` of wall time
while the clock runs is reported as lost; it counts as undecided. Decision time and accuracy
come from ``swarm_robot.core.metrics.trial_metrics``, the function the batch engine uses.

Every input is checked (``swarm_robot.core.guard``): a state is taken only while its topic's
publishers are all the robot's own node (robot_node in /robot_<id>; a state that arrives
while another publisher is on the topic cannot be told from a forged one), and only if it can
be true (``state_problem``: beliefs in [0, 1], a decision with its time, stamps and counters
that do not go back, a stamp not ahead of the clock); /clock only forward and in steps the sim
can make (``ClockGuard``). Rejections are counted by reason (result.json ``rejected``) and
logged, throttled; once a wall second the publishers of /clock, /arena, /trial/result and the
states are looked at, and one that is not the trial's is named (result.json ``intruders``).

Subscriptions:
    /robot_<id>/state (swarm_msgs/RobotState, reliable): one per id in ``robot_ids``.
    /arena (swarm_msgs/Arena, transient-local): the true fill ratio f* and the seed.
    /clock (rosgraph_msgs/Clock): sim time (``use_sim_time`` is on by default).
Publications:
    /trial/result (swarm_msgs/TrialResult, reliable, transient-local): once, at the end.
Parameters (all read-only):
    robot_ids (int[], default [1, 2, 3, 4, 5]): the robots of the trial, 1..65535.
    t_end (double, default 1200.0): trial time limit, s of sim time, (0, 1e6].
    lost_timeout_s (double, default 5.0): wall s without a state before a robot is lost (and
        the clock ran at least LOST_SIM_S = 3 s of sim time, three of a robot's state periods,
        since its last state).
    startup_timeout_s (double, default 120.0): wall s to wait for /clock to start.
    stall_timeout_s (double, default 40.0): wall s without /clock progress, once it ran,
        before giving up.
    output (string, default ''): path of result.json to write ('' = do not write).
    trial_id (string, default ''), seed (int, default 0): copied into the result.
    parameters_file (string, default ''): the trial's parameter file (run_trial.sh's
        params.yaml); its text goes into the result's parameters_yaml, and the strategy and eta
        the result reports are the ones the robots resolve from it (preset, then the file's
        values); without one they are '' and NaN (null in result.json).
    preset (string, default 'paper'), accuracy_at (string, 'end' | 'decision' | '', default ''
        = the preset's): accuracy as the mean belief in the correct answer at the swarm's
        decision time (each robot's last state up to then), or at each robot's decision.
Log: once a wall second while the clock runs, a line
``status: sim <t> s, rtf <r>, decided <k>/<n>`` (rtf: sim s per wall s since /clock started),
which run_trial.sh shows.
Exit status: 0 when the trial ended normally, 1 when robots were lost, 3 when it stalled.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time

import numpy as np
from rclpy.node import Node
from rclpy.parameter import Parameter

from swarm_analysis.node_params import MONITOR_SPECS
from swarm_msgs.msg import Arena, RobotState, TrialResult
from swarm_robot import qos
from swarm_robot.core.guard import ClockGuard, MONOTONE_STATE_FIELDS, Rejections, state_problem
from swarm_robot.core.metrics import trial_metrics
from swarm_robot.node_utils import declare, guard_clock, IntruderWatch, RejectLog, run_node, spin

LOST_SIM_S = 3.0  # sim s the clock must have run since a silent robot's last state

EXIT_OK, EXIT_LOST, EXIT_STALLED = 0, 1, 3


def _stamp_s(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def _state_fields(msg: RobotState) -> dict:
    """The fields of a RobotState that ``state_problem`` judges."""
    out = {k: getattr(msg, k) for k in ('alpha', 'beta', 'belief', 'decision', 'decision_time',
                                        'belief_at_decision') + MONOTONE_STATE_FIELDS}
    out['stamp'] = _stamp_s(msg.header.stamp)
    return out


def _trial_robot_params(path: str) -> tuple[str, float, str]:
    """Strategy, eta and text of the trial's parameter file, as the robots resolve it.

    The robots read the same file (preset, then every robot parameter it sets), so what the
    result reports is what they ran with. No file: strategy '' and eta NaN (not known here).
    """
    if not path:
        return '', math.nan, ''
    from swarm_analysis.core.live import parameters_file, robot_config

    try:
        with open(path, encoding='utf-8') as fh:
            text = fh.read()
    except OSError as exc:
        raise ValueError(f'parameters_file={path!r} is not allowed: cannot read it: '
                         f'{exc.strerror or exc}') from None
    cfg = robot_config(parameters_file(path))
    return cfg.strategy.strategy, float(cfg.strategy.eta), text


class TrialMonitor(Node):

    def __init__(self, **kwargs):
        kwargs.setdefault('parameter_overrides', [])
        if not any(p.name == 'use_sim_time' for p in kwargs['parameter_overrides']):
            kwargs['parameter_overrides'].append(Parameter('use_sim_time', value=True))
        super().__init__('trial_monitor', **kwargs)
        v = declare(self, MONITOR_SPECS)
        g = lambda name: self.get_parameter(name).value  # noqa: E731
        self.strategy, self.eta, self._params_text = _trial_robot_params(v['parameters_file'])
        self.robot_ids = [int(i) for i in g('robot_ids')]
        if len(set(self.robot_ids)) != len(self.robot_ids) or not self.robot_ids:
            raise ValueError(f'robot_ids={self.robot_ids} is not allowed: give distinct ids')
        self.t_end = float(g('t_end'))
        from swarm_robot.core.params import preset
        self.accuracy_at = g('accuracy_at') or preset(g('preset')).decision.accuracy_at
        if self.accuracy_at not in ('end', 'decision'):
            raise ValueError(f'accuracy_at={self.accuracy_at!r} is not allowed: must be one of '
                             "'end', 'decision'")
        self.beliefs: dict = {}    # robot id -> [(sim time of the state, belief)]
        self.lost_timeout_s = float(g('lost_timeout_s'))
        self.stall_timeout_s = float(g('stall_timeout_s'))
        self.startup_timeout_s = float(g('startup_timeout_s'))
        self.output = g('output')

        self.states: dict[int, RobotState] = {}
        self.last_heard: dict[int, float] = {}
        self.heard_sim: dict[int, float] = {}   # sim time of each robot's last state
        self.lost: set[int] = set()
        self.fill: float | None = None
        self.arena_seed = 0
        self.result: TrialResult | None = None
        self.exit_code = EXIT_OK
        self.rejections = Rejections()
        self._reject_log = RejectLog(self)
        self._start_wall = time.monotonic()
        self._last_clock = (-1.0, time.monotonic())
        self._clock_start = None  # (sim, wall) when /clock was first seen running
        self._status_wall = -math.inf

        self.result_pub = self.create_publisher(TrialResult, '/trial/result', qos.LATCHED)
        self.create_subscription(Arena, '/arena', self._on_arena, qos.LATCHED)
        for rid in self.robot_ids:
            self.create_subscription(RobotState, f'/robot_{rid}/state',
                                     lambda msg, rid=rid: self._on_state(rid, msg), qos.STATE)
        if self.get_parameter('use_sim_time').value:
            guard_clock(self, ClockGuard(), lambda reason, t: self._reject(
                reason, f'/clock t={t:.3f} s (the clock is at {self.sim_now():.3f} s)'))
        sources = ('sim_node', 'radio_bridge')
        self.watch = IntruderWatch(self, {
            '/clock': sources, '/arena': sources, '/trial/result': ('trial_monitor',),
            **{f'/robot_{rid}/state': self._own_robot(rid) for rid in self.robot_ids}},
            on_intruder=self._on_intruder)
        # a wall-clock timer: it must run when sim time stops, too
        from rclpy.clock import Clock, ClockType
        self.create_timer(0.05, self._check, clock=Clock(clock_type=ClockType.STEADY_TIME))

    # callbacks -----------------------------------------------------------------------------

    def _on_arena(self, msg: Arena):
        self.fill = float(msg.fill)
        self.arena_seed = int(msg.seed)

    @staticmethod
    def _own_robot(rid: int):
        return lambda name, ns: name == 'robot_node' and ns == f'/robot_{rid}'

    def _reject(self, reason: str, what: str):
        self.rejections.add(reason)
        self._reject_log(reason, what)

    def _on_intruder(self, topic: str, who: str):
        self.get_logger().error(f'publisher {who} on {topic} is not a node of this trial')

    def _on_state(self, rid: int, msg: RobotState):
        topic = f'/robot_{rid}/state'
        if msg.robot_id != rid:
            return self._reject('state_robot_id', f'{topic} carries robot_id={msg.robot_id}')
        foreign = self.watch.foreign(topic)
        if foreign:
            return self._reject('state_foreign_publisher', f'a state on {topic} while '
                                f'{foreign[0].node_namespace}/{foreign[0].node_name} '
                                'publishes there too')
        before = self.states.get(rid)
        problem = state_problem(_state_fields(msg), None if before is None
                                else _state_fields(before), self.sim_now())
        if problem is not None:
            return self._reject(problem, f'a state of robot {rid} stamped '
                                f'{_stamp_s(msg.header.stamp):.3f} s')
        self.states[rid] = msg
        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        self.beliefs.setdefault(rid, []).append((stamp, float(msg.belief)))
        self.last_heard[rid] = time.monotonic()
        self.heard_sim[rid] = self.sim_now()
        if before is not None and (msg.accel_chunks_lost > before.accel_chunks_lost
                                   or msg.samples_missed > before.samples_missed):
            self.get_logger().warning(
                f'robot {rid} is missing sensor data: {msg.accel_chunks_lost} accelerometer '
                f'chunks lost and {msg.samples_missed} sample windows missed so far (a robot '
                "that cannot keep up with the sim's rtf, or a lossy radio link); such a trial is "
                "not like the batch engine's: with the sim, lower --rtf or use --lockstep",
                throttle_duration_sec=10.0)
        if rid in self.lost:
            self.get_logger().warning(f'robot {rid} is heard again after being lost')
            self.lost.discard(rid)

    def _belief_at(self, rid: int, t: float, default: float) -> float:
        """Robot ``rid``'s belief in its last state stamped at or before ``t``."""
        p = default
        for stamp, belief in self.beliefs.get(rid, []):
            if stamp > t + 1e-6:
                break
            p = belief
        return p

    def sim_now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _check(self):
        if self.result is not None:
            return
        wall = time.monotonic()
        now = self.sim_now()
        if now != self._last_clock[0]:
            self._last_clock = (now, wall)
            if self._clock_start is None and now > 0:
                self._clock_start = (now, wall)
        # a robot can only be lost once the clock runs (the sim starts it when every robot is
        # up); one never heard counts from then, not from this node's start
        running_since = self._clock_start[1] if self._clock_start is not None else wall
        since_sim = self._clock_start[0] if self._clock_start is not None else now
        for rid in self.robot_ids:
            heard = max(self.last_heard.get(rid, running_since), running_since)
            # silent while the clock ran on: a robot waited for (a lock-step sim holding the
            # clock) is not lost, the sim is stalled (stall_timeout_s)
            ran = now - max(self.heard_sim.get(rid, since_sim), since_sim)
            if (rid not in self.lost and wall - heard > self.lost_timeout_s and now > 0
                    and ran > LOST_SIM_S):
                self.lost.add(rid)
                self.get_logger().error(
                    f'robot {rid} lost: no state for {wall - heard:.1f} s of wall time')
        alive = [r for r in self.robot_ids if r not in self.lost]
        if self._clock_start is not None and wall - self._status_wall >= 1.0:
            self._status_wall = wall
            self._log_status(now)
        if self.fill is None:
            if wall - self._start_wall > self.startup_timeout_s:
                self.get_logger().error('no /arena received: cannot score the trial')
                self._finish('stalled', now)
            return
        if alive and all(r in self.states and self.states[r].decision != -1 for r in alive):
            self._finish('all_decided', now)
        elif now >= self.t_end:
            self._finish('t_end', now)
        elif not alive and self.states:
            self._finish('robots_lost', now)
        elif self._clock_start is None:
            if wall - self._start_wall > self.startup_timeout_s:
                self.get_logger().error(
                    f'/clock did not start within {self.startup_timeout_s} s')
                self._finish('stalled', now)
        elif wall - self._last_clock[1] > self.stall_timeout_s:
            self.get_logger().error(f'/clock has not advanced for {self.stall_timeout_s} s')
            self._finish('stalled', now)

    def _log_status(self, now: float):
        decided = sum(1 for r in self.robot_ids
                      if r in self.states and self.states[r].decision != -1)
        # the factor over less than half a wall second says nothing yet
        rtf = self._rtf(now) if time.monotonic() - self._clock_start[1] >= 0.5 else None
        self.get_logger().info(
            f'status: sim {now:.1f} s, rtf {"-" if rtf is None else f"{rtf:.1f}"}, '
            f'decided {decided}/{len(self.robot_ids)}')

    # the end -------------------------------------------------------------------------------

    def _finish(self, reason: str, now: float):
        ids = self.robot_ids
        dec = np.array([self._state_field(r, 'decision', -1) for r in ids], dtype=np.int8)
        dtime = np.array([self._state_field(r, 'decision_time', math.nan) for r in ids])
        p_dec = np.array([self._state_field(r, 'belief_at_decision', math.nan) for r in ids])
        p_now = np.array([self._state_field(r, 'belief', 0.5) for r in ids])
        for i, r in enumerate(ids):
            if r in self.lost:
                dec[i], dtime[i], p_dec[i] = -1, math.nan, math.nan
        p_used = np.where(dec >= 0, p_dec, p_now)
        fill = self.fill if self.fill is not None else math.nan
        if self.fill is None:
            m = {'decision_time': self.t_end, 'accuracy': math.nan, 'all_decided': False}
        elif self.accuracy_at == 'end':
            # every robot's belief at the swarm's decision time (its last state up to then)
            t_dec = float(np.max(dtime)) if np.all(dec >= 0) else self.t_end
            p_at = np.array([self._belief_at(r, t_dec, p_now[i]) for i, r in enumerate(ids)])
            m = trial_metrics(dec, dtime, p_used, fill, self.t_end, p_end=p_at,
                              accuracy_at='end')
        else:
            m = trial_metrics(dec, dtime, p_used, fill, self.t_end)
        if self.lost and reason == 'all_decided':
            reason = 'robots_lost'
        g = lambda name: self.get_parameter(name).value  # noqa: E731
        res = TrialResult()
        res.header.stamp = self.get_clock().now().to_msg()
        res.trial_id = g('trial_id')
        res.strategy = self.strategy
        res.eta = self.eta
        res.fill = float(fill)
        res.seed = int(g('seed'))
        res.t_end = self.t_end
        res.end_reason = reason
        res.decision_time = float(m['decision_time'])
        res.accuracy = float(m['accuracy'])
        res.all_decided = bool(m['all_decided']) and not self.lost
        res.robot_ids = ids
        res.decisions = [int(d) for d in dec]
        res.decision_times = [float(t) for t in dtime]
        res.beliefs = [float(p) for p in p_used]
        res.lost_robots = sorted(self.lost)
        res.parameters_yaml = self._parameters_text()
        self.result = res
        self.metrics = {k: (v.item() if hasattr(v, 'item') else v) for k, v in m.items()}
        self.result_pub.publish(res)
        self.exit_code = EXIT_STALLED if reason == 'stalled' else (
            EXIT_LOST if self.lost else EXIT_OK)
        self.get_logger().info(
            f'trial over ({reason}) at t={now:.2f} s: decision time {res.decision_time:.2f} s, '
            f'accuracy {res.accuracy:.4f}, decisions {res.decisions}, lost {res.lost_robots}')
        if self.output:
            self.write_json(self.output, now)

    def _parameters_text(self) -> str:
        return self._params_text

    def _state_field(self, rid, field, default):
        st = self.states.get(rid)
        return getattr(st, field) if st is not None else default

    def result_dict(self, now: float) -> dict:
        res = self.result

        def num(x):
            return None if isinstance(x, float) and math.isnan(x) else x

        robots = []
        for i, rid in enumerate(res.robot_ids):
            st = self.states.get(rid)
            robots.append({
                'robot_id': rid, 'decision': res.decisions[i],
                'decision_time': num(res.decision_times[i]), 'belief': num(res.beliefs[i]),
                'lost': rid in self.lost,
                'alpha': st.alpha if st else None, 'beta': st.beta if st else None,
                'own_observations': st.own_observations if st else 0,
                'decision_changes': st.decision_changes if st else 0,
                'msgs_sent': st.msgs_sent if st else 0,
                'msgs_received': st.msgs_received if st else 0,
                'msgs_dropped': st.msgs_dropped if st else 0,
                'msgs_duplicate': st.msgs_duplicate if st else 0,
                'malformed_inputs': st.malformed_inputs if st else 0,
                'rejected': dict(zip(st.rejected_reasons, (int(n) for n in st.rejected_counts)))
                if st else {},
                'samples_missed': st.samples_missed if st else 0,
                'accel_chunks_lost': st.accel_chunks_lost if st else 0,
            })
        return {
            'trial_id': res.trial_id, 'strategy': res.strategy or None, 'eta': num(res.eta),
            'fill': num(res.fill), 'seed': res.seed, 't_end': res.t_end,
            'end_reason': res.end_reason, 'end_time': now,
            'decision_time': num(res.decision_time), 'accuracy': num(res.accuracy),
            'all_decided': res.all_decided, 'lost_robots': list(res.lost_robots),
            'n_robots': len(res.robot_ids), 'n_decided': self.metrics.get('n_decided'),
            'n_correct': self.metrics.get('n_correct'),
            'robots': robots,
            'rejected': dict(self.rejections.items()),
            'intruders': {t: sorted(w) for t, w in sorted(self.watch.seen.items())},
            'wall_s': time.monotonic() - self._start_wall,
            'rtf': self._rtf(now),
        }

    def _rtf(self, now: float):
        """Real-time factor of the trial: sim s per wall s since /clock started running."""
        if self._clock_start is None:
            return None
        sim0, wall0 = self._clock_start
        wall = time.monotonic() - wall0
        return (now - sim0) / wall if wall > 0 else None

    def write_json(self, path: str, now: float):
        tmp = f'{path}.tmp'
        with open(tmp, 'w') as f:
            json.dump(self.result_dict(now), f, indent=2)
            f.write('\n')
        os.replace(tmp, path)


def _until_result(node: TrialMonitor) -> int:
    spin(node, until=lambda: node.result is not None)
    if node.result is None:
        return EXIT_OK
    # let the latched result reach late subscribers (the recorder) before leaving
    end = time.monotonic() + 0.5
    spin(node, until=lambda: time.monotonic() >= end, poll_s=0.05)
    return node.exit_code


def main(args=None):
    return run_node('trial_monitor', TrialMonitor, args, loop=_until_result)


if __name__ == '__main__':
    sys.exit(main())
