"""trial_monitor in-process: the warning when a robot starts losing sensor data."""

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


def state(rid, chunks=0, missed=0):
    return RobotState(robot_id=rid, accel_chunks_lost=chunks, samples_missed=missed)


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
    assert monitor.malformed == 1 and 1 not in monitor.states
