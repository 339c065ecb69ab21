"""swarm_robot.node_utils: stamps, and the executor loop every node spins."""

import time

import pytest
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.context import Context

from swarm_robot.node_utils import make_executor, spin, to_time

pytestmark = pytest.mark.ros


def test_to_time_rounds_as_a_whole():
    # 80 steps of 0.05 s add up to 3.9999999999999996: 4 s, not 3 s with a wrapped nanosec
    t = 0.0
    for _ in range(80):
        t += 0.05
    assert t != 4.0
    assert (to_time(t).sec, to_time(t).nanosec) == (4, 0)
    assert (to_time(1.25).sec, to_time(1.25).nanosec) == (1, 250_000_000)
    assert (to_time(-0.1).sec, to_time(-0.1).nanosec) == (0, 0)


def test_to_time_never_goes_back_over_a_long_run():
    t, last = 0.0, -1
    for _ in range(200_000):  # 10 000 s of 50 ms steps
        t += 0.05
        s = to_time(t)
        ns = s.sec * 1_000_000_000 + s.nanosec
        assert 0 <= s.nanosec < 1_000_000_000
        assert ns > last
        last = ns


@pytest.mark.parametrize('kind', ['events', 'single'])
def test_spin_fires_timers_and_returns_when_asked(monkeypatch, kind):
    monkeypatch.setenv('SWARM_EXECUTOR', kind)
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        node = rclpy.create_node('spin_probe', context=ctx)
        ticks = []
        node.create_timer(0.01, lambda: ticks.append(time.monotonic()),
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        t0 = time.monotonic()
        spin(node, until=lambda: len(ticks) >= 20, poll_s=0.05)
        # 20 ticks of 10 ms, and spin returns within a poll of the 20th
        assert len(ticks) >= 20
        assert time.monotonic() - t0 < 5.0
        assert time.monotonic() - ticks[19] < 0.5
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)


def test_spin_returns_when_the_context_shuts_down():
    ctx = Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node('spin_probe', context=ctx)
    node.create_timer(0.2, lambda: ctx.try_shutdown(),
                      clock=Clock(clock_type=ClockType.STEADY_TIME))
    t0 = time.monotonic()
    spin(node, poll_s=0.05)
    assert not ctx.ok()
    assert time.monotonic() - t0 < 3.0


def test_an_unknown_executor_is_named(monkeypatch):
    monkeypatch.setenv('SWARM_EXECUTOR', 'multi')
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        node = rclpy.create_node('spin_probe', context=ctx)
        with pytest.raises(ValueError, match="SWARM_EXECUTOR='multi' is not allowed"):
            make_executor(node)
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)


def _node():
    return rclpy.create_node('run_node_probe')


def test_run_node_bad_parameter_is_one_line_exit_2(capfd):
    from swarm_robot.node_utils import run_node

    def factory():
        raise ValueError('tau_ms=-5 is out of range: must be in [1, 1e6]')
    assert run_node('probe', factory, args=[]) == 2
    err = capfd.readouterr().err
    assert err == 'probe: tau_ms=-5 is out of range: must be in [1, 1e6]\n'


def test_run_node_missing_file_is_one_line_exit_2(capfd, tmp_path):
    from swarm_robot.node_utils import run_node

    def factory():
        open(tmp_path / 'world.txt')
    assert run_node('probe', factory, args=[]) == 2
    err = capfd.readouterr().err
    assert err.startswith('probe: [Errno 2] No such file or directory') and err.count('\n') == 1


def test_run_node_bug_in_a_callback_is_a_traceback_exit_1(capfd):
    """A ValueError raised once the node runs is a bug, not a bad parameter."""
    from swarm_robot.node_utils import run_node

    def loop(node):
        raise ValueError('a callback failed')
    assert run_node('probe', _node, args=[], loop=loop) == 1
    err = capfd.readouterr().err
    assert 'Traceback (most recent call last)' in err and 'ValueError: a callback failed' in err
    assert not err.startswith('probe:')


def test_run_node_unexpected_error_while_starting_is_a_traceback(capfd):
    from swarm_robot.node_utils import run_node

    def factory():
        raise AttributeError('no such thing')
    assert run_node('probe', factory, args=[]) == 1
    assert 'Traceback' in capfd.readouterr().err


def test_run_node_bad_params_file_is_one_line(capfd, tmp_path):
    from swarm_robot.node_utils import run_node

    bad = tmp_path / 'p.yaml'
    bad.write_text('/**: [\n')
    assert run_node('probe', _node, args=['--ros-args', '--params-file', str(bad)]) == 2
    err = capfd.readouterr().err
    assert err.startswith(f"probe: --params-file '{bad}' is not valid YAML at line 2")
    assert err.count('\n') == 1


def test_declare_takes_a_whole_number_for_a_double_and_names_a_bad_value():
    from rclpy.parameter import Parameter

    from swarm_robot.core.params import ParamSpec
    from swarm_robot.node_utils import declare

    ctx = Context()
    rclpy.init(context=ctx)
    try:
        spec = {'eta': ParamSpec('float', 0.0, 1e9, default=1000.0)}
        node = rclpy.create_node('declare_probe', context=ctx,
                                 parameter_overrides=[Parameter('eta', value=1500)])
        assert declare(node, spec) == {'eta': 1500.0}
        assert node.get_parameter('eta').type_ == Parameter.Type.DOUBLE
        node.destroy_node()
        node = rclpy.create_node('declare_probe', context=ctx,
                                 parameter_overrides=[Parameter('eta', value=-1.0)])
        with pytest.raises(ValueError, match=r'^eta=-1 is out of range: must be in \[0, 1e9\]$'):
            declare(node, spec)
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
