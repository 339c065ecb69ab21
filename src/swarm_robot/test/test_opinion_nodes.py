"""Node tier: the demo talker and listener on a private rclpy Context, in one process."""

import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

from swarm_robot.opinion_listener import OpinionListener
from swarm_robot.opinion_talker import opinion_values, OpinionTalker

pytestmark = pytest.mark.ros


def test_opinion_values_cycle_the_pattern():
    assert opinion_values('01', 5) == [0, 1, 0, 1, 0]
    with pytest.raises(ValueError, match="pattern='012'"):
        opinion_values('012', 3)


def test_talker_to_listener_in_process():
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        talker = OpinionTalker(context=ctx, parameter_overrides=[
            Parameter('count', value=6), Parameter('sender_id', value=3),
            Parameter('rate_hz', value=100.0), Parameter('pattern', value='1')])
        listener = OpinionListener(context=ctx, parameter_overrides=[
            Parameter('count', value=6)])
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(talker)
        ex.add_node(listener)
        for _ in range(400):
            ex.spin_once(timeout_sec=0.02)
            if listener.satisfied:
                break
        got = listener.received
        assert [m['seq'] for m in got] == [1, 2, 3, 4, 5, 6]
        assert all(m['value'] == 1 and m['sender_id'] == 3 for m in got)
        ex.shutdown()
        talker.destroy_node()
        listener.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
