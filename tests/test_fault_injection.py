"""System tier: the attacks and faults of issue #15 replayed against real trials.

Two trials are started by scripts/run_trial.sh at the same second (A lock-step, fill 0.48;
C free-running, fill 0.8, another seed), each on the domain the script picks for it. While
trial A runs, a hostile rclpy node of its own (tests/hostile_node.py, a separate process on
A's domain) sends forged opinions (senders outside the roster, a seq of 2^32 - 1, a bad kind
and value), sample windows that answer no request, NaN and 1e6 m/s wheel commands, a sample
request out of sequence, /clock times from t = 100000 s on and five spoofed RobotStates that
say every robot decided; then A's recorder is killed with SIGKILL.

A lock-step trial is its batch twin robot by robot (tests/test_lockstep_twin.py), which makes
"the same result as without the attack" exact: A's decisions, decision times, alpha and beta
must equal its twin's; every attack must show in the rejection counts; A must still write
result.json (exit 1 naming the recorder); C's result is its own (its fill, seed and id, no
rejection or intruder); each bag holds only its own trial.
"""

import fcntl
import json
import os
from pathlib import Path
import re
import signal
import subprocess
import sys

from procs import read_bag, ROOT, wait_until
import pytest

from swarm_analysis.core.live import batch_twin

pytestmark = [pytest.mark.system, pytest.mark.slow]
SCRIPT = ROOT / 'scripts' / 'run_trial.sh'
HOSTILE = ROOT / 'tests' / 'hostile_node.py'
ROBOTS = 3


def _start_trial(out: Path, fill: str, seed: int, params: Path, *mode) -> subprocess.Popen:
    env = dict(os.environ)
    env.pop('ROS_DOMAIN_ID', None)      # the script picks a free domain for each trial
    return subprocess.Popen(
        ['bash', str(SCRIPT), '--out', str(out), '--strategy', 'soft', '--fill', fill,
         '--seed', str(seed), '--robots', str(ROBOTS), '--t-end', '120', *mode,
         '--params', str(params)],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True)


def _domain(out: Path) -> int:
    return int((out / 'domain.txt').read_text().split()[1])


def _pid(out: Path, name: str) -> int:
    for line in (out / 'pids.txt').read_text().splitlines():
        if line.split()[0] == name:
            return int(line.split()[1])
    raise KeyError(name)


@pytest.fixture(scope='module')
def trials(tmp_path_factory):
    root = tmp_path_factory.mktemp('fault_injection')
    params = root / 'params.yaml'
    # decisions after ~60-100 s of sim time: the trial outlasts the attacks and the kill
    params.write_text('theta_o: 40\n')
    a, c = root / 'a', root / 'c'
    pa = _start_trial(a, '0.48', 3, params, '--lockstep')
    pc = _start_trial(c, '0.8', 5, params, '--rtf', '10')
    hostile = None
    try:
        # generous deadlines: both trials start ~15 processes on two busy cores
        assert wait_until(lambda: (a / 'domain.txt').is_file(), 120), 'trial a did not start'
        env = dict(os.environ, ROS_DOMAIN_ID=str(_domain(a)))
        hostile = subprocess.run([sys.executable, str(HOSTILE), '--robots', str(ROBOTS)],
                                 env=env, capture_output=True, text=True, timeout=300)
        assert hostile.returncode == 0, hostile.stdout + hostile.stderr[-3000:]
        os.kill(_pid(a, 'recorder'), signal.SIGKILL)
        out_a = pa.communicate(timeout=600)
        out_c = pc.communicate(timeout=600)
    finally:
        for p in (pa, pc):
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGINT)
                p.wait(60)
    return {'a': (a, pa.returncode, out_a), 'c': (c, pc.returncode, out_c),
            'hostile': json.loads(hostile.stdout.splitlines()[-1])}


def _robots(res: dict) -> list:
    return [(r['decision'], r['decision_time'], r['alpha'], r['beta']) for r in res['robots']]


def _twin(out: Path) -> list:
    t = batch_twin(out)
    return list(zip(t['robot_decision'], t['robot_decision_time'], t['robot_alpha'],
                    t['robot_beta']))


def test_the_attacked_trial_is_its_twin_and_survives_its_recorder(trials):
    a, rc, (stdout, stderr) = trials['a']
    assert rc == 1, stderr[-3000:]                  # the recorder died: named, not hidden
    assert "node 'recorder' died" in stderr and 'recorder_died' in stderr, stderr[-3000:]
    res = json.loads((a / 'result.json').read_text())
    assert res['end_reason'] == 'all_decided', stderr[-3000:]
    assert _robots(res) == _twin(a)
    assert any(d != -1 for d, *_ in _robots(res))


def test_every_attack_is_counted(trials):
    a, _, _ = trials['a']
    res = json.loads((a / 'result.json').read_text())
    sent = trials['hostile']['sent']
    r1 = res['robots'][0]['rejected']
    assert r1.get('opinion_sender', 0) == 50, r1
    for reason in ('opinion_seq_jump', 'opinion_kind', 'opinion_value'):
        assert r1.get(reason, 0) == 1, (reason, r1)
    assert r1.get('window_seq', 0) == sent['windows'], r1
    assert 1 <= r1.get('clock_jump', 0) <= sent['clock'], r1
    assert r1.get('foreign_publisher', 0) >= 1, r1
    # the monitor: every spoofed state rejected, the rogue clock too, the intruder named
    states = sum(n for k, n in res['rejected'].items() if k.startswith('state_'))
    assert states >= sent['states'], res['rejected']
    assert 1 <= res['rejected'].get('clock_jump', 0) <= sent['clock'], res['rejected']
    assert '/hostile' in res['intruders'].get('/clock', []), res['intruders']
    log = (a / 'logs' / 'sim_node.log').read_text()
    last = [line for line in log.splitlines() if 'stopped at' in line][-1]
    counts = dict(re.findall(r', (\w+) (\d+)', last))
    assert 1 <= int(counts.get('cmd_not_finite', 0)) <= 5, last
    assert 1 <= int(counts.get('cmd_clamped', 0)) <= 5, last
    assert counts.get('request_seq') == '1', last


def test_the_concurrent_trial_is_its_own(trials):
    c, rc, (_, stderr) = trials['c']
    assert rc == 0, stderr[-3000:]
    res = json.loads((c / 'result.json').read_text())
    assert res['trial_id'] == 'c' and res['seed'] == 5
    assert res['fill'] == pytest.approx(0.8) and res['rejected'] == {}
    assert res['intruders'] == {} and res['end_reason'] == 'all_decided'
    # 20 of 25 tiles vibrate: after 40 own samples each, every robot decides "vibrating"
    # (a robot of trial a, fill 0.48, would not)
    assert [r['decision'] for r in res['robots']] == [1] * ROBOTS
    # nothing of another trial reached it (a free-running robot on a busy machine may still
    # reject a window of its own that came after it gave up waiting: window_seq)
    foreign = {'foreign_publisher', 'opinion_sender', 'wrong_robot', 'clock_jump'}
    assert not [r['rejected'] for r in res['robots'] if foreign & set(r['rejected'])]
    assert _domain(c) != _domain(trials['a'][0])


def test_each_bag_holds_only_its_own_trial(trials):
    for key, fill in (('a', 0.48), ('c', 0.8)):
        out = trials[key][0]
        _, msgs, _ = read_bag(out / 'bag')
        assert [m.fill for m in msgs['/arena']] == [pytest.approx(fill)], key
        assert {s.robot_id for i in range(1, ROBOTS + 1)
                for s in msgs.get(f'/robot_{i}/state', [])} <= set(range(1, ROBOTS + 1))
    # c's bag is whole and ends with its own result
    _, msgs, _ = read_bag(trials['c'][0] / 'bag')
    assert [r.trial_id for r in msgs['/trial/result']] == ['c']


def test_an_exported_domain_is_honoured_and_a_taken_one_refused(tmp_path):
    env = dict(os.environ, ROS_DOMAIN_ID='57', SWARM_DOMAIN_LOCK_DIR=str(tmp_path / 'locks'))
    (tmp_path / 'locks').mkdir()
    with open(tmp_path / 'locks' / '57.lock', 'w') as held:
        fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)   # another trial holds domain 57
        r = subprocess.run(['bash', str(SCRIPT), '--out', str(tmp_path / 'x'), '--fill', '0.5',
                            '--seed', '1', '--robots', '1'], env=env, capture_output=True,
                           text=True, timeout=120)
    assert r.returncode == 2, r.stderr
    assert r.stderr.strip().splitlines() == [
        f"run_trial: ROS_DOMAIN_ID 57 is taken by another trial on this machine (lock "
        f"{tmp_path / 'locks' / '57.lock'}); give another or none"]
    # free, it is the trial's domain
    p = subprocess.Popen(['bash', str(SCRIPT), '--out', str(tmp_path / 'y'), '--fill', '0.5',
                          '--seed', '1', '--robots', '1', '--no-record'], env=env,
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                         start_new_session=True)
    try:
        assert wait_until(lambda: (tmp_path / 'y' / 'domain.txt').is_file(), 120)
        assert _domain(tmp_path / 'y') == 57
    finally:
        os.killpg(p.pid, signal.SIGINT)
        p.communicate(timeout=120)


def test_the_sim_refuses_a_domain_whose_clock_is_taken(tmp_path):
    import rclpy
    from rclpy.context import Context
    from rosgraph_msgs.msg import Clock

    ctx = Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node('other_sim', context=ctx)
    try:
        node.create_publisher(Clock, '/clock', 1)
        r = subprocess.run(['ros2', 'run', 'swarm_sim', 'sim_node'], capture_output=True,
                           text=True, timeout=120)
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    assert r.returncode == 2, r.stderr
    # one line says why (found before the sim publishes, it is the only line; found while it
    # waits for its robots, after its start-up log line)
    lines = [x for x in r.stderr.splitlines() if x.startswith('sim_node: ')]
    assert len(lines) == 1 and lines[0].startswith('sim_node: /clock already has a '
                                                   'publisher on ROS_DOMAIN_ID='), r.stderr
    assert '/other_sim' in lines[0] and 'Traceback' not in r.stderr
