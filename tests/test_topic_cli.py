"""System tier: ros2 topic list / echo / hz against a live talker started with ros2 run."""

import re
import subprocess

from procs import wait_until
import pytest
import yaml

pytestmark = pytest.mark.system

HZ = re.compile(r'average rate: ([0-9.]+)\n\tmin: ([0-9.]+)s max: ([0-9.]+)s '
                r'std dev: ([0-9.]+)s window: (\d+)')


def test_list_echo_and_hz_on_a_live_talker(procs, ros2_cmd):
    count, rate_hz = 250, 50.0
    # the talker sends once all three readers (hz, echo, echo --once) have matched, then waits
    # settle_s = 2 s for their side of the discovery: every reader sees the whole stream
    talker = procs.start([ros2_cmd, 'run', 'swarm_robot', 'opinion_talker', '--ros-args',
                          '-p', f'count:={count}', '-p', f'rate_hz:={rate_hz}',
                          '-p', 'sender_id:=5', '-p', 'subscribers:=3', '-p', 'wait_s:=120.0',
                          '-p', 'settle_s:=2.0'])
    hz = procs.start([ros2_cmd, 'topic', 'hz', '/swarm/broadcast'])
    echo = procs.start([ros2_cmd, 'topic', 'echo', '/swarm/broadcast', '-n', '3'])
    field = procs.start([ros2_cmd, 'topic', 'echo', '/swarm/broadcast',
                         'swarm_msgs/msg/Opinion', '--once', '--field', 'sender_id'])
    # `topic list` shows what is discovered when it runs: ask until the talker is up
    listings = []

    def listed():
        listings.append(subprocess.run([ros2_cmd, 'topic', 'list', '-t'], capture_output=True,
                                       text=True, timeout=60))
        return '/swarm/broadcast [swarm_msgs/msg/Opinion]' in listings[-1].stdout.splitlines()

    assert wait_until(listed, 60.0, interval=0.2), listings[-1].stdout
    assert all(r.returncode == 0 for r in listings), listings[-1].stderr

    out, err = echo.communicate(timeout=60)
    assert echo.returncode == 0, err
    assert out.count('\n---\n') == 3
    docs = [d for d in yaml.safe_load_all(out) if d is not None]
    assert len(docs) == 3
    assert [list(d) for d in docs] == [['stamp', 'sender_id', 'seq', 'value', 'kind']] * 3
    first = docs[0]['seq']
    assert [d['seq'] for d in docs] == [first, first + 1, first + 2]
    assert {d['sender_id'] for d in docs} == {5}
    assert [d['value'] for d in docs] == [[0, 1, 1, 0][(s - 1) % 4] for s in
                                          (first, first + 1, first + 2)]

    out, err = field.communicate(timeout=60)
    assert field.returncode == 0, err
    assert out == '5\n---\n'

    _out, err = talker.communicate(timeout=180)
    assert talker.returncode == 0, err
    procs.stop(hz)
    reports = HZ.findall(hz.stdout.read())
    assert reports, 'ros2 topic hz printed no rate'
    windows = [int(r[4]) for r in reports]
    assert windows == sorted(windows) and 1 <= windows[-1] <= count - 1
    for rate, lo, hi, std, _n in reports:
        rate, lo, hi, std = map(float, (rate, lo, hi, std))
        assert lo - 5e-4 <= 1 / rate <= hi + 5e-4  # the mean period lies within [min, max]
        assert std <= (hi - lo) / 2 + 1e-3  # a population std dev is at most half the range
    # the talker's timer fires every 1 / 50 s and never catches up a missed period, so the rate
    # over the last window (>= 50 periods) is at most 50 Hz plus arrival jitter (10 %); a busy
    # machine delays callbacks, so the lower bound is generous (half the nominal rate)
    rate = float(reports[-1][0])
    assert windows[-1] >= 50, reports
    assert 0.5 * rate_hz <= rate <= 1.1 * rate_hz, reports
