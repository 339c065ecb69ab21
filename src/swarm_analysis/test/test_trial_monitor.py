"""trial_monitor in-process: the warning when a robot starts losing sensor data; states that
cannot be true, or that come while a foreign node publishes on the topic, are rejected."""

import pytest
import rclpy
from rclpy.context import Context
from rclpy.parameter import Parameter

from swarm_analysis.trial_monitor import TrialMonitor
from swarm_msgs.msg import RobotState

pytestmark = pytest.mark.ros


@pytest.fixture
def monitor(tmp_path):
    ctx = Context()
    rclpy.init(context=ctx)
    node = TrialMonitor(context=ctx, parameter_overrides=[
        Parameter('robot_ids', value=[1, 2]),
        Parameter('output', value=str(tmp_path / 'result.json'))])
    yield node
    node.destroy_node()
    rclpy.try_shutdown(context=ctx)


def state(rid, chunks=0, missed=0, **kw):
    kw = {'alpha': 1.0, 'beta': 1.0, 'belief': 0.5, **kw}
    return RobotState(robot_id=rid, accel_chunks_lost=chunks, samples_missed=missed, **kw)


def test_a_robot_losing_sensor_data_is_named(monitor, capfd):
    monitor._on_state(1, state(1))
    monitor._on_state(2, state(2, chunks=4))  # a first state: nothing to compare with
    monitor._on_state(1, state(1))            # nothing lost since
    assert 'missing sensor data' not in capfd.readouterr().err
    monitor._on_state(1, state(1, chunks=3, missed=1))
    err = capfd.readouterr().err
    assert 'robot 1 is missing sensor data: 3 accelerometer chunks lost and 1 sample ' \
           'windows missed so far' in err
    assert 'robot 2' not in err


def test_a_state_with_another_robots_id_is_counted_not_kept(monitor):
    monitor._on_state(1, state(2))
    assert monitor.rejections.by_reason == {'state_robot_id': 1} and 1 not in monitor.states


def test_impossible_states_are_rejected_by_reason(monitor):
    monitor._on_state(1, state(1, belief=2.0))
    monitor._on_state(1, state(1, decision=1, decision_time=float('nan')))  # when?
    monitor._on_state(1, state(1, own_observations=4))
    monitor._on_state(1, state(1, own_observations=3))  # a counter went back
    assert monitor.rejections.by_reason == {'state_values': 1, 'state_decision': 1,
                                            'state_counters': 1}
    assert monitor.states[1].own_observations == 4


def test_states_are_rejected_while_a_foreign_node_publishes_on_the_topic(monitor):
    import time

    intruder = rclpy.create_node('intruder', context=monitor.context)
    try:
        pub = intruder.create_publisher(RobotState, '/robot_1/state', 10)
        end = time.monotonic() + 30.0   # generous: graph discovery inside one process
        while not monitor.watch.foreign('/robot_1/state') and time.monotonic() < end:
            time.sleep(0.05)
        monitor._on_state(1, state(1, decision=0, decision_time=0.0, belief_at_decision=0.9))
        assert 1 not in monitor.states
        assert monitor.rejections.by_reason == {'state_foreign_publisher': 1}
        monitor.watch.check()
        assert monitor.watch.seen == {'/robot_1/state': {'/intruder'}}
        intruder.destroy_publisher(pub)
        while monitor.watch.foreign('/robot_1/state') and time.monotonic() < end:
            time.sleep(0.05)
        monitor._on_state(1, state(1))
        assert 1 in monitor.states
    finally:
        intruder.destroy_node()
