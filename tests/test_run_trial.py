"""System tier: scripts/run_trial.sh end to end, its bag read back with rosbags alone."""

import json
import os
from pathlib import Path
import signal
import subprocess
import time

import numpy as np
from procs import read_bag, ROOT, wait_until
import pytest

pytestmark = [pytest.mark.system, pytest.mark.slow]
SCRIPT = ROOT / 'scripts' / 'run_trial.sh'
FAST = ROOT / 'tests' / 'data' / 'fast_params.yaml'


def run_trial(out: Path, *args, timeout=240):
    env = dict(os.environ)
    env.pop('ROS_DOMAIN_ID', None)  # the script must choose its own
    return subprocess.run(['bash', str(SCRIPT), '--out', str(out), *args], env=env,
                          capture_output=True, text=True, timeout=timeout)




@pytest.fixture(scope='module')
def trial(tmp_path_factory):
    out = tmp_path_factory.mktemp('trial') / '007'   # a folder name YAML reads as a number
    r = run_trial(out, '--strategy', 'soft', '--fill', '0.48', '--seed', '11', '--robots', '3',
                  '--t-end', '120', '--rtf', '10', '--params', str(FAST), '--record-sensors')
    return out, r


def test_script_prints_the_result_and_leaves_the_files(trial):
    out, r = trial
    assert r.returncode == 0, r.stderr[-3000:]
    result = json.loads(r.stdout[r.stdout.index('{'):])
    assert result == json.loads((out / 'result.json').read_text())
    assert result['trial_id'] == '007'          # the folder's name, as a string
    assert result['end_reason'] in ('all_decided', 't_end')
    assert [rb['robot_id'] for rb in result['robots']] == [1, 2, 3]
    assert (out / 'params.yaml').is_file() and (out / 'bag' / 'metadata.yaml').is_file()
    names = [line.split()[0] for line in (out / 'pids.txt').read_text().splitlines()]
    assert set(names) == {'recorder', 'trial_monitor', 'dashboard', 'robot_1', 'robot_2',
                          'robot_3', 'sim_node'}
    for line in (out / 'pids.txt').read_text().splitlines():
        pid = int(line.split()[1])
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)  # every process was stopped


def test_bag_has_every_topic_with_its_type(trial):
    out, _ = trial
    types, msgs, qos = read_bag(out / 'bag')
    expect = {'/clock': 'rosgraph_msgs/msg/Clock', '/arena': 'swarm_msgs/msg/Arena',
              '/swarm/broadcast': 'swarm_msgs/msg/Opinion',
              '/trial/result': 'swarm_msgs/msg/TrialResult',
              '/sim/poses': 'geometry_msgs/msg/PoseArray',
              '/viz/arena': 'visualization_msgs/msg/MarkerArray',
              '/viz/robots': 'visualization_msgs/msg/MarkerArray'}
    for i in (1, 2, 3):
        expect[f'/robot_{i}/state'] = 'swarm_msgs/msg/RobotState'
        expect[f'/robot_{i}/cmd_vel'] = 'geometry_msgs/msg/Twist'
        expect[f'/robot_{i}/sample'] = 'swarm_msgs/msg/SampleWindow'
        expect[f'/robot_{i}/sample_request'] = 'swarm_msgs/msg/SampleRequest'
        expect[f'/robot_{i}/pose_gt'] = 'geometry_msgs/msg/PoseStamped'
        for s in ('center', 'left', 'right'):
            expect[f'/robot_{i}/tof/{s}'] = 'sensor_msgs/msg/Range'
    for topic, msgtype in expect.items():
        assert types.get(topic) == msgtype, topic
        assert msgs.get(topic), f'no messages on {topic}'
    # the broadcast was offered best-effort (reliability 2 in rosbag2's enum), states reliable
    assert qos['/swarm/broadcast'][0].reliability.value == 2
    assert qos['/robot_1/state'][0].reliability.value == 1


def test_the_sims_windows_are_the_robots_window_s(trial):
    """fast_params.yaml sets window_s: 0.3 for the robots; the sim, reading the same trial
    parameter file, makes windows of 0.3 s x 350 Hz = 105 samples (the default is 175)."""
    out, _ = trial
    _, msgs, _ = read_bag(out / 'bag')
    for i in (1, 2, 3):
        windows = msgs[f'/robot_{i}/sample']
        assert windows
        assert {(len(w.az), w.sample_rate_hz) for w in windows} == {(105, 350.0)}


def test_bag_counts_agree_with_what_the_nodes_report(trial):
    out, _ = trial
    _, msgs, _ = read_bag(out / 'bag')
    result = json.loads((out / 'result.json').read_text())
    heard = {}
    for m in msgs['/swarm/broadcast']:
        heard.setdefault(m.sender_id, []).append(m.seq)
    for rb in result['robots']:
        rid = rb['robot_id']
        states = msgs[f'/robot_{rid}/state']
        last = states[-1]  # the robots run on until they are stopped, after the result
        seqs = heard.get(rid, [])
        assert len(set(seqs)) == len(seqs), 'a recorded opinion is duplicated'
        # best-effort: the recorder may miss an opinion, never invent one
        assert set(seqs) <= set(range(1, last.msgs_sent + 1))
        assert len(seqs) >= 0.95 * last.msgs_sent, (rid, len(seqs), last.msgs_sent)
        assert last.msgs_sent == last.own_observations
        assert last.alpha + last.beta == 2 + last.own_observations + last.msgs_received
        # what the monitor reported is one of the states the robot published
        assert any((s.alpha, s.beta, s.msgs_sent) == (rb['alpha'], rb['beta'], rb['msgs_sent'])
                   for s in states)


def test_result_json_matches_the_trial_result_in_the_bag(trial):
    out, _ = trial
    _, msgs, _ = read_bag(out / 'bag')
    result = json.loads((out / 'result.json').read_text())
    (res,) = msgs['/trial/result']
    assert res.end_reason == result['end_reason']
    assert res.decision_time == pytest.approx(result['decision_time'])
    assert res.accuracy == pytest.approx(result['accuracy'])
    assert list(res.decisions) == [rb['decision'] for rb in result['robots']]
    assert res.strategy == 'soft' and res.seed == 11
    (arena,) = msgs['/arena']
    assert res.fill == pytest.approx(arena.fill) and sum(arena.vibrating) == 12


def test_bad_arguments_are_named(tmp_path):
    never = tmp_path / 'never'
    r = subprocess.run(['bash', str(SCRIPT), '--strategy', 'bold', '--fill', '0.5', '--seed',
                        '1', '--robots', '5', '--out', str(never)], capture_output=True,
                       text=True, timeout=30)
    assert r.returncode == 2 and "--strategy 'bold' is not allowed" in r.stderr
    r = subprocess.run(['bash', str(SCRIPT), '--strategy', 'none', '--fill', '1.5', '--seed',
                        '1', '--robots', '5', '--out', str(never)], capture_output=True,
                       text=True, timeout=30)
    assert r.returncode == 2 and "--fill '1.5'" in r.stderr
    assert not never.exists()


def test_killing_a_robot_ends_the_trial_with_a_clear_error(tmp_path):
    out = tmp_path / 'killed'
    env = dict(os.environ)
    env.pop('ROS_DOMAIN_ID', None)
    p = subprocess.Popen(['bash', str(SCRIPT), '--out', str(out), '--strategy', 'none',
                          '--fill', '0.48', '--seed', '5', '--robots', '3', '--t-end', '300',
                          '--rtf', '10'], env=env, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        pids = out / 'pids.txt'
        assert wait_until(lambda: pids.is_file() and 'sim_node' in pids.read_text(), 60)
        log = out / 'logs' / 'sim_node.log'
        # wait until the trial is running (the sim has started the clock) and time has passed;
        # with P* no robot can decide before ~200 s of sim time (theta_o = 85 samples)
        assert wait_until(lambda: log.is_file() and 'clock started' in log.read_text(), 90)
        time.sleep(2)
        pid = int(dict(line.split() for line in pids.read_text().splitlines())['robot_2'])
        os.kill(pid, signal.SIGKILL)
        stdout, stderr = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
    assert p.returncode != 0
    assert "node 'robot_2' died" in stderr
    result = json.loads((out / 'result.json').read_text())
    assert result['lost_robots'] == [2]
    assert result['end_reason'] in ('robots_lost', 't_end')
    types, msgs, _ = read_bag(out / 'bag')  # still readable
    assert msgs['/robot_1/state'] and msgs['/trial/result']
    # the default bag of a sim trial: everything but the sim's sensor streams
    assert msgs['/robot_1/cmd_vel'] and msgs['/sim/poses'] and msgs['/swarm/broadcast']
    assert msgs['/clock'] and msgs['/arena'] and msgs['/robot_1/pose_gt']
    assert not [t for t in types if t.endswith('/accel') or '/tof/' in t]


def test_the_bag_reads_as_sample_records_for_the_analyses(trial):
    """A recorded live trial is one more source of SampleRecords (issue 9): one sample per own
    observation of each robot, positions from the ground truth, usable as either side of the
    similarity measures."""
    from swarm_analysis.core.data import real_calibration_dir
    from swarm_analysis.core.realdata import load_records

    out, _ = trial
    _, msgs, _ = read_bag(out / 'bag')
    rec = load_records(out / 'bag')
    for rid in (1, 2, 3):
        last = msgs[f'/robot_{rid}/state'][-1]
        mine = rec.robot == rid
        assert mine.sum() == last.own_observations
        assert rec.obs[mine].sum() == last.own_positive
    assert ((rec.x > 0) & (rec.x < 1) & (rec.y > 0) & (rec.y < 1)).all()
    # the bag as the simulated side against a real run. Expected from the parameters
    # (tests/data/fast_params.yaml): a sample at most every tau = 0.6 s of the robot's clock, on
    # the sim's 0.05 s steps, so each robot's mean gap, (last - first) / (n - 1), is at least
    # 0.6 - 0.05 s; on an idle machine all gaps are in [0.6, 0.65] s, with both cores busy the
    # robots fell behind the free-running sim and the mean was 0.72 s, so the upper bound is a
    # generous 2 tau. A sample's time in the bag is that of the state reporting it: a robot can
    # report several windows in one state (gaps of 0, then longer ones), which moves single
    # gaps between bins (seen: 54 % in the 0.5-1.0 s bin with both cores busy), not the mean
    real = real_calibration_dir() / 'CAL_1.csv'
    r = subprocess.run(['swarm-analysis', 'similarity', '--real', str(real), '--sim',
                        str(out / 'bag'), '--json'], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    sim = json.loads(r.stdout)
    states = [msgs[f'/robot_{rid}/state'][-1] for rid in (1, 2, 3)]
    assert sim['counts']['samples_sim'] == sum(s.own_observations for s in states)
    assert sim['counts']['gaps_sim'] == sum(s.own_observations - 1 for s in states)
    v = sim['vectors']
    assert sum(v['time_sim']) == pytest.approx(1.0)             # no gap beyond 15 s
    edges = np.array(v['time_edges'])
    hist_mean = float(np.dot(v['time_sim'], (edges[1:] + edges[:-1]) / 2))
    for rid in (1, 2, 3):
        t = np.sort(rec.t[rec.robot == rid])
        assert 0.6 - 0.05 <= (t[-1] - t[0]) / (len(t) - 1) <= 2 * 0.6, rid
    # bin centres: a gap in [0.6, 0.65] counts as 0.75 s; with gaps moved between bins the mean
    # of the centres stays within a bin width (0.5 s) of the mean gap
    assert 0.6 - 0.05 - 0.5 <= hist_mean <= 2 * 0.6 + 0.5, hist_mean


def test_lockstep_trial_waits_for_every_robot(tmp_path):
    """--lockstep: the sim steps only when every robot has answered the previous step."""
    import re

    out = tmp_path / 'lockstep'
    r = run_trial(out, '--strategy', 'positive', '--fill', '0.48', '--seed', '3', '--robots',
                  '2', '--t-end', '15', '--lockstep', '--no-record', '--params', str(FAST))
    assert r.returncode == 0, r.stderr[-3000:]
    result = json.loads((out / 'result.json').read_text())
    assert result['end_reason'] in ('all_decided', 't_end')
    log = (out / 'logs' / 'sim_node.log').read_text()
    steps, late = map(int, re.search(r'after (\d+) steps.*late lock-step steps (\d+)',
                                     log).groups())
    assert steps >= 15 / 0.05 * 0.9 or result['end_reason'] == 'all_decided'
    # a step goes ahead without a robot only after lockstep_timeout_s (2 s) of waiting: never,
    # since every robot answers every clock (the clock once jumped back a second at some whole
    # seconds, and the robots rightly did not answer it)
    assert late == 0, f'{late} of {steps} lock-step steps went ahead without a robot'
    # the sim stops a second past t_end (run_trial.sh sets t_stop) instead of running on
    stopped = float(re.search(r'stopped at t=(\S+) s', log).group(1))
    assert stopped <= 15 + 1 + 1e-6


def test_rugbotsim_runs_the_robots_at_its_eta(tmp_path):
    """--preset rugbotsim supplies every robot value: the robots run at its eta 1500 (their
    log line says so) and result.json reports the eta they ran with."""
    out = tmp_path / 'rugbotsim'
    r = run_trial(out, '--preset', 'rugbotsim', '--fill', '0.48', '--seed', '4', '--robots',
                  '2', '--t-end', '20', '--rtf', '10', '--no-record')
    assert r.returncode == 0, r.stderr[-3000:]
    result = json.loads((out / 'result.json').read_text())
    assert result['eta'] == 1500.0 and result['strategy'] == 'soft'
    for i in (1, 2):
        log = (out / 'logs' / f'robot_{i}.log').read_text()
        assert f'robot {i} of 2: strategy=soft eta=1500 preset=rugbotsim' in log, log[-2000:]


def test_params_cannot_silently_override_a_flag(tmp_path):
    from swarm_robot.core.params import preset, save_config

    best = tmp_path / 'best_params.yaml'
    save_config(preset('paper'), best)  # as swarm-analysis pso writes it: strategy soft, eta 1000
    r = subprocess.run(['bash', str(SCRIPT), '--strategy', 'none', '--eta', '1500', '--params',
                        str(best), '--fill', '0.5', '--seed', '1', '--robots', '2', '--out',
                        str(tmp_path / 'never')], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert r.stderr == ('run_trial: --strategy none conflicts with strategy: soft in '
                        'best_params.yaml\n')
    assert not (tmp_path / 'never').exists()


@pytest.mark.parametrize('script', ['run_trial.sh', 'run_experiment.sh'])
@pytest.mark.parametrize('option', ['--fill', '--seed', '--out', '--robots'])
def test_an_option_without_its_value_is_an_error_not_a_hang(tmp_path, script, option):
    args = {'run_trial.sh': ['--fill', '0.5', '--seed', '1', '--robots', '2', '--out',
                             str(tmp_path / 'never')],
            'run_experiment.sh': ['--trials', '1']}[script]
    r = subprocess.run(['bash', str(ROOT / 'scripts' / script), *args, option],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    prog = script.removesuffix('.sh')
    assert r.stderr == f'{prog}: argument {option}: expected one argument\n'
