"""System tier: a trial recorded with every core busy keeps every message it subscribed to.

scripts/run_trial.sh records a 3-robot trial with the sim's sensor streams while one CPU-bound
process per core runs (procs.BusyCores). Expected, independent of the recorder's own counts:
the sim publishes /clock once per step (dt = 0.05 s) and three ToF ranges per robot per step:
from the first message of each stream the recorder has, every later one up to its last must be
in the bag. `ros2 bag info`
must show no message lost on any topic.
"""

import json
import os
import subprocess

import numpy as np
from procs import BusyCores, read_bag, ROOT
import pytest

pytestmark = [pytest.mark.system, pytest.mark.slow]


def stamp_s(t) -> float:
    return t.sec + t.nanosec * 1e-9


def test_a_trial_recorded_with_every_core_busy_loses_nothing(tmp_path, ros2_cmd):
    out = tmp_path / 'busy'
    env = dict(os.environ)
    env.pop('ROS_DOMAIN_ID', None)
    with BusyCores():
        r = subprocess.run(['bash', str(ROOT / 'scripts' / 'run_trial.sh'), '--out', str(out),
                            '--strategy', 'soft', '--fill', '0.48', '--seed', '11', '--robots',
                            '3', '--t-end', '60', '--rtf', '10', '--params',
                            str(ROOT / 'tests' / 'data' / 'fast_params.yaml'),
                            '--record-sensors'], env=env, capture_output=True, text=True,
                           timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    assert json.loads((out / 'result.json').read_text())['end_reason'] in ('all_decided',
                                                                           't_end')
    types, msgs, _qos = read_bag(out / 'bag')
    steps = np.round(np.array([stamp_s(m.clock) for m in msgs['/clock']]) / 0.05).astype(int)
    assert len(steps) > 100
    assert np.array_equal(steps, np.arange(steps[0], steps[0] + len(steps)))
    for rid in (1, 2, 3):
        for side in ('center', 'left', 'right'):
            tof = np.round(np.array([stamp_s(m.header.stamp) for m in
                                     msgs[f'/robot_{rid}/tof/{side}']]) / 0.05).astype(int)
            assert np.array_equal(tof, np.arange(tof[0], tof[0] + len(tof))), (rid, side)
    info = subprocess.run([ros2_cmd, 'bag', 'info', str(out / 'bag')], capture_output=True,
                          text=True, timeout=60)
    assert info.returncode == 0, info.stderr
    counts = [line for line in info.stdout.splitlines() if '| Received: ' in line]
    assert len(counts) == len(types), info.stdout
    assert all('| Lost: 0 |' in line for line in counts), info.stdout
    assert 'Recorder lost:     0' in info.stdout
