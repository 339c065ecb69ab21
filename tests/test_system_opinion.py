"""System tier: two processes started with `ros2 run` exchange swarm_msgs/Opinion."""

import json

import pytest

pytestmark = pytest.mark.system


def test_two_nodes_exchange_opinions_over_best_effort(procs, ros2_cmd):
    count = 12
    listener = procs.start([ros2_cmd, 'run', 'swarm_robot', 'opinion_listener', '--ros-args',
                            '-p', f'count:={count}', '-p', 'timeout_s:=30.0'])
    talker = procs.start([ros2_cmd, 'run', 'swarm_robot', 'opinion_talker', '--ros-args',
                          '-p', f'count:={count}', '-p', 'sender_id:=7', '-p', "pattern:='011'",
                          '-p', 'rate_hz:=50.0'])
    out, err = listener.communicate(timeout=60)
    assert listener.returncode == 0, err
    talker.wait(30)
    assert talker.returncode == 0, talker.stderr.read()
    got = [json.loads(line) for line in out.splitlines() if line.startswith('{')]
    assert [m['seq'] for m in got] == list(range(1, count + 1))
    assert [m['value'] for m in got] == [0, 1, 1] * (count // 3)
    assert {m['sender_id'] for m in got} == {7}
    assert {m['kind'] for m in got} == {0}
