"""The installed ros2 front end on the built workspace: every executable is listed and runs."""

import subprocess

from procs import wait_until
from test_packaging import PY_PACKAGES, setup_kwargs


def test_pkg_executables_lists_every_console_script(ros2_cmd):
    out = subprocess.run([ros2_cmd, 'pkg', 'executables'], capture_output=True, text=True,
                         timeout=60, check=True).stdout.splitlines()
    for pkg in PY_PACKAGES:
        for spec in setup_kwargs(pkg)['entry_points']['console_scripts']:
            name = spec.split('=')[0].strip()
            assert f'{pkg} {name}' in out, f'{pkg} {name} missing from ros2 pkg executables'


def test_ros2_run_starts_a_node_with_ros_args(procs, ros2_cmd):
    """`--ros-args` reaches the node: it joins the graph under the remapped name and reports
    the parameter given on the command line through its parameter service."""
    from rcl_interfaces.srv import GetParameters
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    p = procs.start([ros2_cmd, 'run', 'swarm_robot', 'opinion_listener', '--ros-args',
                     '-p', 'timeout_s:=300.5', '-r', '__node:=renamed_listener'])
    ctx = Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node('frontend_probe', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    try:
        # generous deadlines: discovery and a cold interpreter take seconds on a busy machine
        assert wait_until(lambda: 'renamed_listener' in node.get_node_names(), 60), (
            f'renamed_listener not in the graph: {node.get_node_names()}')
        assert 'opinion_listener' not in node.get_node_names()
        cli = node.create_client(GetParameters, '/renamed_listener/get_parameters')
        assert cli.wait_for_service(timeout_sec=60)
        fut = cli.call_async(GetParameters.Request(names=['timeout_s']))
        ex.spin_until_future_complete(fut, timeout_sec=60)
        assert fut.done(), 'no answer from /renamed_listener/get_parameters within 60 s'
        assert [v.double_value for v in fut.result().values] == [300.5]
    finally:
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    assert p.poll() is None, p.communicate()[1]
    procs.stop(p, timeout=30)               # SIGINT: the node ends its spin loop and exits 0
    assert p.returncode == 0, p.communicate()[1]
