"""The installed ros2 front end on the built workspace: every executable is listed and runs."""

import subprocess

from test_packaging import PY_PACKAGES, setup_kwargs


def test_pkg_executables_lists_every_console_script(ros2_cmd):
    out = subprocess.run([ros2_cmd, 'pkg', 'executables'], capture_output=True, text=True,
                         timeout=60, check=True).stdout.splitlines()
    for pkg in PY_PACKAGES:
        for spec in setup_kwargs(pkg)['entry_points']['console_scripts']:
            name = spec.split('=')[0].strip()
            assert f'{pkg} {name}' in out, f'{pkg} {name} missing from ros2 pkg executables'


def test_ros2_run_starts_a_node_with_ros_args(procs, ros2_cmd):
    p = procs.start([ros2_cmd, 'run', 'swarm_robot', 'opinion_listener', '--ros-args',
                     '-p', 'timeout_s:=0.5', '-r', '__node:=renamed_listener'])
    out, err = p.communicate(timeout=60)
    assert p.returncode == 0, err
