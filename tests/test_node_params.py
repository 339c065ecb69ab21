"""System tier: every node started as a user would (ros2 run) rejects a bad parameter, a bad
file or bad ROS arguments with one line naming it and exit code 2, without a traceback."""

import os
import subprocess

from procs import ROOT
import pytest

pytestmark = pytest.mark.system

BAD = [
    ('swarm_robot', 'robot_node', ['-p', 'robot_id:=1', '-p', 'tau_ms:=-5.0'],
     'robot_node: tau_ms=-5 is out of range: must be in [1, 1e6]'),
    ('swarm_robot', 'robot_node', ['-p', 'robot_id:=1', '-p', 'strategy:=bold'],
     "robot_node: strategy='bold' is not allowed: must be one of 'none', 'positive', 'soft'"),
    ('swarm_robot', 'robot_node', ['-p', 'robot_id:=1', '-p', 'eta:=abc'],
     "robot_node: eta='abc' is not allowed: must be a number in [0, 1e9]"),
    ('swarm_robot', 'robot_node', ['-p', 'robot_id:=1', '-p', 'pause_ms:=3000.0'],
     'robot_node: pause_ms=3000 is out of range: with pause_in_tau it must be in [0, '
     'tau_ms=2025)'),
    ('swarm_sim', 'sim_node', ['-p', 'world_file:=no_such_world.txt'],
     "sim_node: world_file='no_such_world.txt' is not allowed: no such file"),
    ('swarm_sim', 'sim_node', ['-p', 'n_robots:=300'],
     'sim_node: n_robots=300 is out of range: must be in [1, 250]'),
    ('swarm_sim', 'sim_node', ['-p', 'dt:=0.0005'],
     'sim_node: dt=0.0005 is out of range: must be in [0.001, 0.2]'),
    ('swarm_analysis', 'trial_monitor', ['-p', 't_end:=-1.0'],
     'trial_monitor: t_end=-1 is out of range: must be in (0, 1e6]'),
    ('swarm_analysis', 'trial_monitor', ['-p', 'parameters_file:=no_such_params.yaml'],
     "trial_monitor: parameters_file='no_such_params.yaml' is not allowed: cannot read it"),
    ('swarm_analysis', 'recorder', ['-p', 'storage:=zip'],
     "recorder: storage='zip' is not allowed"),
    ('swarm_sim', 'radio_bridge', ['-p', 'port:=no_such_port', '-p', 'baudrate:=5'],
     'radio_bridge: baudrate=5 is out of range: must be in [1200, 1.2e7]'),
    ('swarm_sim', 'virtual_swarm', ['-p', 'pty_link:=no_such_link', '-p', 'rtf:=-1.0'],
     'virtual_swarm: rtf=-1 is out of range: must be in [0.1, 10]'),
    ('swarm_tracker', 'camera_node', ['-p', 'source:=tv'],
     "camera_node: error: source='tv' is not allowed"),
]


def ros2_run(pkg, exe, ros_args, timeout=90):
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    return subprocess.run(['ros2', 'run', pkg, exe, '--ros-args', *ros_args], env=env,
                          capture_output=True, text=True, timeout=timeout, cwd=ROOT)


def one_line(r):
    lines = [line for line in r.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, r.stderr
    assert 'Traceback' not in r.stderr
    return lines[0]


@pytest.mark.parametrize('pkg,exe,ros_args,message', BAD, ids=[f'{b[1]}-{b[2][-1]}'
                                                                 for b in BAD])
def test_a_bad_parameter_is_one_line_and_exit_2(pkg, exe, ros_args, message):
    r = ros2_run(pkg, exe, ros_args)
    assert r.returncode == 2, r.stderr
    line = one_line(r)
    assert line.startswith(message), line


@pytest.mark.parametrize('exe', ['robot_node', 'sim_node', 'trial_monitor'])
def test_a_missing_or_corrupt_params_file_is_one_line(tmp_path, exe):
    pkg = {'robot_node': 'swarm_robot', 'sim_node': 'swarm_sim'}.get(exe, 'swarm_analysis')
    r = ros2_run(pkg, exe, ['--params-file', str(tmp_path / 'none.yaml')])
    assert r.returncode == 2
    assert one_line(r) == (f"{exe}: --params-file '{tmp_path / 'none.yaml'}': cannot read "
                           'it: No such file or directory')
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/**:\n  ros__parameters: [1,\n')
    r = ros2_run(pkg, exe, ['--params-file', str(bad)])
    assert r.returncode == 2
    assert one_line(r).startswith(f"{exe}: --params-file '{bad}' is not valid YAML at line 3")
