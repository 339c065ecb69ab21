"""System tier: a whole trial through the radio bridge (scripts/run_trial.sh --backend bridge):
five virtual robots on a pty (virtual_swarm), radio_bridge, robot nodes, monitor and recorder,
each its own process; the gateway is unplugged mid-trial and plugged back in. The bag is read
back with rosbags alone."""

import json
import os
import signal
import subprocess
import time

from procs import read_bag, ROOT, wait_until
import pytest

from swarm_sim.core import protocol as P

pytestmark = [pytest.mark.system, pytest.mark.slow]
SCRIPT = ROOT / 'scripts' / 'run_trial.sh'
FAST = ROOT / 'tests' / 'data' / 'fast_params.yaml'
N = 5
UNPLUG_AFTER_S = 6.0     # wall s after /clock started (no robot can decide before ~11 s)
UNPLUG_FOR_S = 2.5
RATE = 350.0 / 13        # accel packets per second per robot ('mag' mode)


def _s(stamp) -> float:
    return stamp.sec + 1e-9 * stamp.nanosec





@pytest.fixture(scope='module')
def trial(tmp_path_factory):
    """Run the trial; unplug the virtual gateway (SIGUSR1 to virtual_swarm) for 2.5 s."""
    out = tmp_path_factory.mktemp('bridge') / 'run'
    env = dict(os.environ)
    env.pop('ROS_DOMAIN_ID', None)
    p = subprocess.Popen(['bash', str(SCRIPT), '--out', str(out), '--backend', 'bridge',
                          '--strategy', 'soft', '--fill', '0.2', '--seed', '11', '--robots',
                          str(N), '--t-end', '40', '--params', str(FAST), '--timeout', '150'],
                         env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         start_new_session=True)
    plug = {}
    try:
        logs = out / 'logs'

        def logged(name, text):
            f = logs / f'{name}.log'
            return lambda: f.is_file() and text in f.read_text(errors='replace')

        assert wait_until(logged('radio_bridge', '/clock starts'), 90), 'the trial did not start'
        time.sleep(UNPLUG_AFTER_S)
        pids = dict(line.split() for line in (out / 'pids.txt').read_text().splitlines())
        pid = int(pids['virtual_swarm'])
        os.kill(pid, signal.SIGUSR1)
        plug['unplugged'] = wait_until(logged('virtual_swarm', 'unplugged the gateway'), 5)
        time.sleep(UNPLUG_FOR_S)
        os.kill(pid, signal.SIGUSR2)
        plug['replugged'] = wait_until(logged('virtual_swarm', 'replugged the gateway'), 5)
        stdout, stderr = p.communicate(timeout=150)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
    return out, p.returncode, stdout, stderr, plug


@pytest.fixture(scope='module')
def bag(trial):
    return read_bag(trial[0] / 'bag')


def test_the_script_runs_the_whole_trial_and_leaves_a_sim_trials_files(trial):
    out, rc, stdout, stderr, plug = trial
    assert rc == 0, stderr[-3000:]
    assert plug == {'unplugged': True, 'replugged': True}
    result = json.loads(stdout[stdout.index('{'):])
    assert result == json.loads((out / 'result.json').read_text())
    assert result['end_reason'] in ('all_decided', 't_end') and result['lost_robots'] == []
    assert [rb['robot_id'] for rb in result['robots']] == list(range(1, N + 1))
    # the arena: 5 of 25 tiles, as drawn from the seed, announced by the bridge
    tiles = [ln for ln in (out / 'world.txt').read_text().splitlines() if ln[:1].isdigit()]
    assert len(tiles) == 5 and result['fill'] == pytest.approx(0.2)
    # real time: the bridge's trial clock runs at the wall's rate
    assert result['rtf'] == pytest.approx(1.0, abs=0.05)
    names = [line.split()[0] for line in (out / 'pids.txt').read_text().splitlines()]
    assert set(names) == {'recorder', 'trial_monitor', 'dashboard', 'virtual_swarm',
                          'radio_bridge', *[f'robot_{i}' for i in range(1, N + 1)]}
    for line in (out / 'pids.txt').read_text().splitlines():
        with pytest.raises(ProcessLookupError):
            os.kill(int(line.split()[1]), 0)               # every process was stopped
    assert (out / 'bag' / 'metadata.yaml').is_file()


def test_the_bag_holds_a_sim_trials_topics_and_the_radios(bag):
    types, msgs, qos = bag
    expect = {'/clock': 'rosgraph_msgs/msg/Clock', '/arena': 'swarm_msgs/msg/Arena',
              '/swarm/broadcast': 'swarm_msgs/msg/Opinion',
              '/trial/result': 'swarm_msgs/msg/TrialResult',
              '/radio/raw_frames': 'swarm_msgs/msg/RadioFrame',
              '/radio/link': 'diagnostic_msgs/msg/DiagnosticArray'}
    for i in range(1, N + 1):
        expect[f'/robot_{i}/state'] = 'swarm_msgs/msg/RobotState'
        expect[f'/robot_{i}/cmd_vel'] = 'geometry_msgs/msg/Twist'
        expect[f'/robot_{i}/accel'] = 'swarm_msgs/msg/AccelChunk'
        for s in ('center', 'left', 'right'):
            expect[f'/robot_{i}/tof/{s}'] = 'sensor_msgs/msg/Range'
    for topic, msgtype in expect.items():
        assert types.get(topic) == msgtype, topic
        assert msgs.get(topic), f'no messages on {topic}'
    assert qos['/swarm/broadcast'][0].reliability.value == 2       # best effort
    assert qos['/radio/raw_frames'][0].reliability.value == 1      # reliable
    # the accel stream is the robots' magnitudes at 350 Hz, 13 a packet
    m = msgs['/robot_3/accel'][-1]
    assert m.robot_id == 3 and m.sample_rate_hz == 350.0 and len(m.az) == 13
    assert not any(m.ax) and not any(m.ay) and min(m.az) > 0


def test_the_result_in_the_bag_is_result_json_and_the_counts_agree(trial, bag):
    out = trial[0]
    _, msgs, _ = bag
    result = json.loads((out / 'result.json').read_text())
    (res,) = msgs['/trial/result']
    assert res.end_reason == result['end_reason'] and res.seed == 11
    assert res.decision_time == pytest.approx(result['decision_time'])
    assert res.accuracy == pytest.approx(result['accuracy'])
    assert list(res.decisions) == [rb['decision'] for rb in result['robots']]
    (arena,) = msgs['/arena']
    assert sum(arena.vibrating) == 5 and res.fill == pytest.approx(arena.fill)
    heard = {}
    for op in msgs['/swarm/broadcast']:
        heard.setdefault(op.sender_id, []).append(op.seq)
    for rb in result['robots']:
        last = msgs[f'/robot_{rb["robot_id"]}/state'][-1]
        seqs = heard.get(rb['robot_id'], [])
        assert len(set(seqs)) == len(seqs) and set(seqs) <= set(range(1, last.msgs_sent + 1))
        # best effort: the recorder (not waited for by the bridge's clock) may miss one or two
        assert len(seqs) >= 0.95 * last.msgs_sent - 2
        assert last.alpha + last.beta == 2 + last.own_observations + last.msgs_received
        assert last.own_observations >= 10                  # the robots sensed the arena


def _accel_replay(raw_frames):
    """Per robot, (stamp, chunk_seq) of every accel packet in the RX raw frames, through a
    fresh BridgeEndpoint (the replay of docs/radio-protocol.md section 8)."""
    ep = P.BridgeEndpoint(range(1, N + 1))
    out = {i: [] for i in range(1, N + 1)}
    for m in raw_frames:
        if m.direction != 0 or not m.valid:
            continue
        t = _s(m.header.stamp)
        for e in ep.on_frame(P.decode_frame(bytes(m.data)), t):
            if isinstance(e, P.AccelEvent):
                out[e.robot_id].append((t, e.chunk_seq))
    return out


def test_unplugging_the_gateway_loses_only_what_was_sent_meanwhile(bag):
    _, msgs, _ = bag
    rx = [m for m in msgs['/radio/raw_frames'] if m.direction == 0]
    assert all(m.valid for m in rx)                     # no line garbage, even at the unplug
    t_rx = [_s(m.header.stamp) for m in rx]
    gaps = sorted(((b - a, a, b) for a, b in zip(t_rx, t_rx[1:])), reverse=True)
    (gap, t_a, t_b), second = gaps[0], gaps[1]
    # one silence of the unplug (plus the bridge's reconnection, reconnect_s 0.5 s), no other
    # as long: a busy machine may hold the virtual robots or the bridge for a fraction of a
    # second (0.502 s seen with both cores loaded), never for half the unplug
    assert UNPLUG_FOR_S - 0.3 < gap < UNPLUG_FOR_S + 2.0 and second[0] < UNPLUG_FOR_S / 2
    replay = _accel_replay(msgs['/radio/raw_frames'])
    missed_in_gap = 0
    for i in range(1, N + 1):
        seqs = [q for _, q in replay[i]]
        steps = [b - a for a, b in zip(seqs, seqs[1:])]
        # the record holds every accel packet the gateway delivered, before the unplug and
        # after it: the sequence steps by one everywhere but once
        assert sorted(steps)[-2] == 1 and steps.count(1) == len(steps) - 1, i
        lost = max(steps) - 1
        assert abs(lost - gap * RATE) < 0.6 * RATE, (i, lost, gap)
        # the robot node saw the same gap: its accel_chunks_lost rose by it
        states = msgs[f'/robot_{i}/state']
        before = [s for s in states if _s(s.header.stamp) < t_a]
        after = [s for s in states if _s(s.header.stamp) > t_b + 1.0]
        assert before and after
        # before the unplug only the odd best-effort chunk between bridge and robot is lost
        # (a few on a loaded machine): at most 5 % of what was sent, plus 5
        assert before[-1].accel_chunks_lost <= 0.05 * RATE * UNPLUG_AFTER_S + 5
        assert after[-1].accel_chunks_lost - before[-1].accel_chunks_lost >= lost - 2
        # and a sample window that fell inside the silence found no samples (whether one did
        # depends on where the robot's walk was: counted over the swarm below)
        missed_in_gap += after[-1].samples_missed - before[-1].samples_missed
        # the published chunks are those of the record (best effort: the recorder may have
        # missed a few, never invented one)
        pub = [m.seq for m in msgs[f'/robot_{i}/accel']]
        assert set(pub) <= set(seqs) and len(pub) >= 0.95 * len(seqs)
    assert missed_in_gap > 0
    # /clock ran on through the silence; the link report shows it and the reconnection
    clock = [_s(m.clock) for m in msgs['/clock']]
    assert any(t_a + 0.5 < c < t_b - 0.5 for c in clock)
    gw = [(_s(a.header.stamp), {kv.key: kv.value for kv in s.values})
          for a in msgs['/radio/link'] for s in a.status if s.name == 'radio_bridge: gateway']
    up = [i for i, (_, v) in enumerate(gw) if v['connected'] == 'True']
    down = [t for t, v in gw[up[0]:] if v['connected'] == 'False']   # after the first connect
    assert down and all(t_a <= t <= t_b + 1.0 for t in down)
    assert all(t == 0.0 for t, _ in gw[:up[0]])            # no trial time before it
    assert gw[-1][1]['connected'] == 'True' and gw[-1][1]['connects'] == '2'
    robots = {s.name: {kv.key: kv.value for kv in s.values}
              for s in msgs['/radio/link'][-1].status}
    for i in range(1, N + 1):
        assert int(robots[f'radio_bridge: robot_{i}']['lost']) >= gap * RATE - 0.6 * RATE


def test_bridge_arguments_are_checked(tmp_path):
    base = ['bash', str(SCRIPT), '--strategy', 'soft', '--fill', '0.2', '--seed', '1',
            '--robots', '2', '--out', str(tmp_path / 'never')]
    world = tmp_path / 'world.txt'
    world.write_text('1,1\n')
    for extra, message in (
            (['--backend', 'sim', '--world', str(world)], 'need --backend bridge'),
            (['--backend', 'bridge', '--port', str(tmp_path / 'no-tty')], 'no such device'),
            (['--backend', 'bridge', '--port', '/dev/null'], '--port needs --world FILE'),
            (['--backend', 'bridge', '--port', '/dev/null', '--world', str(world), '--rtf', '2'],
             'real robots run in real time'),
            (['--backend', 'bridge', '--lockstep'], '--lockstep needs --backend sim'),
            (['--backend', 'bridge', '--radio-loss', '1.5'], "--radio-loss '1.5' is not allowed")):
        r = subprocess.run(base + extra, capture_output=True, text=True, timeout=30)
        assert r.returncode == 2 and message in r.stderr, (extra, r.stderr)
    assert not (tmp_path / 'never').exists()
