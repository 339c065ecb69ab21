"""Node tier: sim_node and two robot_nodes in lock-step, on a private rclpy Context in one
process, equal the batch engine's trial 0 of the same seed, robot by robot.

The sim stops at the batch twin's stop time (``t_stop``), so the robots' last step is the
batch's last: every robot's decision, decision time, alpha and beta must then be the twin's.
"""

import dataclasses
import time

import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock

from swarm_msgs.msg import RobotState
from swarm_robot import qos
from swarm_robot.core.params import preset
from swarm_robot.robot_node import RobotNode
from swarm_sim.core.batch import run_batch
from swarm_sim.core.world import WorldConfig
from swarm_sim.sim_node import SimNode

pytestmark = pytest.mark.ros

FAST = dict(tau_ms=600.0, pause_ms=300.0, window_s=0.3, theta_o=12)
SEED, N = 6, 2


# beyond the paper (docs/studies.md): robot 1 silent, the honest robot tracking, the surface
# changing from nothing to everything vibrating at 20 s (sim_node's fill_after, t_change_s)
BEYOND = dict(world=dict(fill=0.0, fill_after=1.0, t_change_s=20.0, faulty=1, fault='silent'),
              robot=dict(track_tau_s=10.0))


@pytest.mark.parametrize('beyond', [False, True], ids=['paper', 'beyond_paper'])
def test_sim_and_robot_nodes_in_lockstep_are_the_batch_twin(beyond):
    base = preset('paper')
    extra = BEYOND['robot'] if beyond else {}
    cfg = dataclasses.replace(
        base, walk=dataclasses.replace(base.walk, tau_ms=FAST['tau_ms'],
                                       pause_ms=FAST['pause_ms']),
        decision=dataclasses.replace(base.decision, theta_o=FAST['theta_o'], **extra),
        sensing=dataclasses.replace(base.sensing, window_s=FAST['window_s']),
        strategy=dataclasses.replace(base.strategy, strategy='none'))
    world = {'fill': 0.48, **(BEYOND['world'] if beyond else {})}
    twin = run_batch(cfg, SEED, [0], WorldConfig(n_robots=N, **world), t_end=120.0).records[0]
    assert twin['n_decided'] == N - twin['n_faulty'], 'the test needs decisions to compare'
    if beyond:
        assert twin['all_decided'] and twin['t_stop'] > 20.0, 'the change must be followed'
    t_stop = twin['t_stop']

    ctx = Context()
    rclpy.init(context=ctx)
    nodes = []
    try:
        listener = Node('monitor_stand_in', context=ctx)   # the monitor the sim waits for
        for i in range(1, N + 1):
            listener.create_subscription(RobotState, f'/robot_{i}/state', lambda m: None,
                                         qos.STATE)
        listener.create_subscription(Clock, '/clock', lambda m: None, qos.CLOCK)
        nodes.append(listener)
        robots = []
        for i in range(1, N + 1):
            over = [Parameter('robot_id', value=i), Parameter('n_robots', value=N),
                    Parameter('seed', value=SEED), Parameter('lockstep', value=True),
                    Parameter('strategy', value='none')]
            over += [Parameter(k, value=v) for k, v in {**FAST, **extra}.items()]
            if beyond and i == 1:
                over.append(Parameter('fault', value=BEYOND['world']['fault']))
            robots.append(RobotNode(context=ctx, namespace=f'/robot_{i}',
                                    parameter_overrides=over))
        nodes += robots
        sim_over = [
            Parameter('n_robots', value=N), Parameter('seed', value=SEED),
            Parameter('lockstep', value=True), Parameter('t_stop', value=float(t_stop)),
            Parameter('wait_for_robots_s', value=60.0), Parameter('fill', value=world['fill'])]
        if beyond:
            sim_over += [Parameter(k, value=float(world[k])) for k in ('fill_after', 't_change_s')]
        sim = SimNode(context=ctx, parameter_overrides=sim_over)
        nodes.append(sim)
        ex = SingleThreadedExecutor(context=ctx)
        for n in nodes:
            ex.add_node(n)
        # generous: ~2000 steps of four nodes in one process on a busy machine
        deadline = time.monotonic() + 300.0
        while time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.01)
            if all(r.robot.last_step is not None and r.robot.last_step >= t_stop - 1e-9
                   for r in robots):
                break
        assert all(r.robot.last_step is not None and r.robot.last_step >= t_stop - 1e-9
                   for r in robots), [r.robot.last_step for r in robots]
        live = [(int(r.robot.state.d_f[0]), float(r.robot.state.decision_time[0]),
                 float(r.robot.state.alpha[0]), float(r.robot.state.beta[0])) for r in robots]
        batch = list(zip(twin['robot_decision'], twin['robot_decision_time'],
                         twin['robot_alpha'], twin['robot_beta']))
        assert live == batch
        assert sim.late_steps == 0
        ex.shutdown()
    finally:
        for n in nodes:
            n.destroy_node()
        rclpy.try_shutdown(context=ctx)
