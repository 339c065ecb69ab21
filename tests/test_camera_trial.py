"""System tier: a simulated trial seen by the simulated overhead camera, tracked by camera_node.

``scripts/run_trial.sh --camera``: sim_node renders the arena and the robots' markers every
0.5 s of sim time (swarm_tracker's SyntheticCamera, 1080p mono8) and publishes them with their
CameraInfo; camera_node tracks them; the recorder keeps the tracked poses and the sim's ground
truth. A frame is rendered from the poses of the step it is stamped with, and camera_node
stamps its poses with the frame's stamp, so the tracked and true poses are matched by stamp
(the frame period is a multiple of the ground-truth period, so every frame time is a
ground-truth time). The accuracy asked for by issue #7: mean position error <= 2 mm, max
<= 5 mm, mean yaw error <= 1 deg, no false ids.
"""

import json
import math
import os
from pathlib import Path
import subprocess

from procs import ROOT
import pytest
from rosbags.highlevel import AnyReader
import yaml

pytestmark = [pytest.mark.system, pytest.mark.slow]
SCRIPT = ROOT / 'scripts' / 'run_trial.sh'
FAST = ROOT / 'tests' / 'data' / 'fast_params.yaml'
ROBOTS = 3            # of the 5 robots the tracker's default config knows
T_END = 24.0          # s of sim time: 48 frames at the default camera_period_s of 0.5 s
RTF = 3.0             # 6 frames per wall second: rendering and tracking keep up on 2 cores


def _ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def _yaw(q) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def _wanted(topic: str) -> bool:
    return (topic.endswith(('/pose_gt', '/pose_tracked')) or topic.startswith('/tracker/')
            or topic == '/camera/camera_info')


def read_topics(bag: Path):
    """topic -> [message] for the poses, the tracker's topics and the camera_info."""
    out = {}
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if _wanted(c.topic)]
        for c in conns:
            out.setdefault(c.topic, [])
        for conn, _, raw in reader.messages(connections=conns):
            out[conn.topic].append(reader.deserialize(raw, conn.msgtype))
    return out


@pytest.fixture(scope='module')
def trial(tmp_path_factory):
    base = tmp_path_factory.mktemp('camera_trial')
    out = base / 'run'
    # the fast robots (a sample every ~1 s, so they drive often), but no decision: the trial
    # runs to T_END whatever the robots observe
    params = yaml.safe_load(FAST.read_text())
    params['theta_o'] = 100000
    (base / 'params.yaml').write_text(yaml.safe_dump(params))
    env = dict(os.environ)
    env.pop('ROS_DOMAIN_ID', None)  # the script chooses its own
    r = subprocess.run(['bash', str(SCRIPT), '--out', str(out), '--camera', '--strategy', 'soft',
                        '--fill', '0.48', '--seed', '11', '--robots', str(ROBOTS), '--t-end',
                        str(T_END), '--rtf', str(RTF), '--params', str(base / 'params.yaml'),
                        '--timeout', '150'],
                       env=env, capture_output=True, text=True, timeout=180)
    assert r.returncode == 0, r.stderr[-3000:]
    topics = read_topics(out / 'bag')
    end_time = json.loads((out / 'result.json').read_text())['end_time']
    return out, topics, end_time


def test_camera_node_ran_and_every_process_was_stopped(trial):
    out, _, _ = trial
    pids = dict(line.split() for line in (out / 'pids.txt').read_text().splitlines())
    assert 'camera_node' in pids and 'sim_node' in pids
    for pid in pids.values():
        with pytest.raises(ProcessLookupError):
            os.kill(int(pid), 0)
    assert 'camera_info: 1920x1080, fx=1350.0' in (out / 'logs' / 'camera_node.log').read_text()


def test_tracked_poses_agree_with_the_ground_truth(trial):
    _, topics, end_time = trial
    frames = {_ns(m.header.stamp) for m in topics['/camera/camera_info']}
    # frames all along the trial (no robot decides: it ends at T_END)
    assert end_time >= T_END and len(frames) >= 0.9 * T_END / 0.5, (len(frames), end_time)
    pos_mm, yaw_deg, unmatched = [], [], 0
    for i in range(1, ROBOTS + 1):
        truth = {_ns(m.header.stamp): m.pose for m in topics[f'/robot_{i}/pose_gt']}
        tracked = topics[f'/robot_{i}/pose_tracked']
        # robot i was found in (nearly) every frame the recorder saw
        assert len(tracked) >= 0.9 * len(frames), (i, len(tracked), len(frames))
        # the recorder subscribes to each topic once it has discovered it: it may miss the
        # first ground-truth poses of a robot; compare from its first recorded one on
        first = min(truth)
        for m in tracked:
            stamp = _ns(m.header.stamp)
            if stamp < first:
                continue
            gt = truth.get(stamp)
            if gt is None:
                unmatched += 1
                continue
            pos_mm.append(1e3 * math.hypot(m.pose.position.x - gt.position.x,
                                           m.pose.position.y - gt.position.y))
            d = _yaw(m.pose.orientation) - _yaw(gt.orientation)
            yaw_deg.append(abs(math.degrees((d + math.pi) % (2 * math.pi) - math.pi)))
    n = len(pos_mm)
    mean_pos, max_pos = sum(pos_mm) / n, max(pos_mm)
    mean_yaw, max_yaw = sum(yaw_deg) / n, max(yaw_deg)
    print(f'\ncamera trial: {n} tracked poses matched by stamp ({unmatched} unmatched) over '
          f'{len(frames)} frames x {ROBOTS} robots; position error mean {mean_pos:.3f} mm, max '
          f'{max_pos:.3f} mm; yaw error mean {mean_yaw:.3f} deg, max {max_yaw:.3f} deg')
    assert unmatched == 0                           # every frame stamp is a ground-truth stamp
    assert n >= 0.9 * len(frames) * ROBOTS
    assert mean_pos <= 2.0 and max_pos <= 5.0
    assert mean_yaw <= 1.0


def test_no_false_ids(trial):
    _, topics, _ = trial
    # robots 4 and 5 of the tracker's config are not in this trial: never reported
    for i in range(ROBOTS + 1, 6):
        assert not topics.get(f'/robot_{i}/pose_tracked')
    arrays = topics['/tracker/poses']
    assert arrays
    for arr in arrays:
        assert len(arr.poses) == 5
        assert all(math.isnan(p.position.x) for p in arr.poses[ROBOTS:])
    diag = topics['/tracker/diagnostics']
    values = {kv.key: kv.value for kv in diag[-1].status[0].values}
    assert values['unknown_ids'] == '0' and values['rejected_jumps'] == '0'
    assert values['heights_corrected'] == 'true' and values['camera_info'] == 'received'
