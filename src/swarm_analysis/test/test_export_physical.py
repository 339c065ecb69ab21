"""Export / import round trips, the physical-robot fit and the edge report, on hand-made data."""

import json

import numpy as np
import pandas as pd

from swarm_analysis.cli import main
from swarm_analysis.core.export import write_real_csv, write_webots_folder
from swarm_analysis.core.physical import _cycle_s, cycles, fit_physical, on_frame_grid
from swarm_analysis.core.realdata import load_records, SampleRecords
from swarm_analysis.core.similarity import edge_report

WORLD = np.zeros((5, 5), dtype=bool)
WORLD[:, 2:] = True   # columns 2-4 vibrate: the edge to the still column 1 is at x = 0.4


def _records():
    return SampleRecords.from_columns(
        robot=np.array([1, 2, 1, 2]), t=np.array([0.5, 0.7, 3.6, 3.8]),
        x=np.array([0.1, 0.55, 0.39, 0.9]), y=np.array([0.1, 0.3, 0.75, 0.95]),
        energy=np.array([0.6, 2.5, 1.7, 3.1]), obs=np.array([0, 1, 1, 1]),
        alpha=np.array([1.0, 2.0, 2.0, 3.0]), beta=np.array([2.0, 1.0, 2.0, 1.0]),
        belief=np.array([0.75, 0.25, 0.5, 0.125]), run_names=('r',))


def _same_samples(a, b, obs=True, y_atol=0.0):
    a = a.select(np.lexsort((a.t, a.robot)))
    b = b.select(np.lexsort((b.t, b.robot)))
    for c in ('robot', 't', 'x', 'energy', 'alpha', 'beta', 'belief', 'col', 'row'):
        np.testing.assert_array_equal(getattr(a, c), getattr(b, c), err_msg=c)
    np.testing.assert_allclose(a.y, b.y, rtol=0, atol=y_atol)
    if obs:
        np.testing.assert_array_equal(a.obs, b.obs)


def test_real_csv_round_trip(tmp_path):
    rec = _records()
    p = write_real_csv(rec, tmp_path / 'run.csv')
    df = pd.read_csv(p, na_values=['None'])
    assert list(df.columns)[1:] == ['Timestamp', 'ROV Number', 'Marker ID', 'X Meter',
                                    'Y Meter', 'Energy', 'Alpha', 'Beta', 'Belief', 'd_f',
                                    'Swarm Send', 'Swarm Recv', 'Collision Time', 'Sense Time']
    assert not df.isna().any().any()          # the authors' reader drops rows with a gap
    assert df['Swarm Send'].tolist() == [1, 1, 2, 2]
    back = load_records(p)
    _same_samples(rec, back, obs=False)       # the real CSV does not carry O
    assert (back.obs == -1).all()


def test_webots_folder_round_trip_and_line_format(tmp_path):
    rec = _records()
    log = write_webots_folder(rec, WORLD, tmp_path / 'Instance_3', 3)
    assert log.name == 'webots_log_3.txt'
    first = [float(v) for v in log.read_text().splitlines()[0].split(',')]
    assert len(first) == 19
    # print flag, time, robot, E, message, p, alpha, beta, sends, recvs, a/(a+b), own mean,
    # x, y flipped (the processor's |1 - y|), ..., d_f
    assert first[:9] == [1.0, 0.5, 1.0, 0.6, 0.0, 0.75, 1.0, 2.0, 1.0]
    assert first[10] == 1.0 / 3.0 and first[11] == 0.0
    assert first[12] == 0.1 and first[13] == 1.0 - 0.1 and first[18] == 2.0
    lines = (tmp_path / 'Instance_3' / 'world.txt').read_text().split()
    assert len(lines) == 15 and '2,0' in lines and '1,0' not in lines   # col,row
    back = load_records(tmp_path / 'Instance_3')
    assert back.run_names == ('Instance_3',)
    _same_samples(rec, back, y_atol=1e-15)   # y goes through size - y and back


def test_exported_batch_run_passes_calibrate_and_similarity(tmp_path, capsys):
    world = tmp_path / 'world.txt'
    world.write_text(''.join(f'{c},{r}\n' for r, c in zip(*np.nonzero(WORLD))))
    out = tmp_path / 'exp'
    assert main(['export', '--simulate', '--world', str(world), '--trials', '1', '--t-end',
                 '120', '--format', 'real-csv', '--out', str(out)]) == 0
    csv = sorted(out.glob('*.csv'))
    assert len(csv) == 1
    assert main(['calibrate-threshold', '--data', str(csv[0]), '--world', str(world),
                 '--json']) == 0
    cal = json.loads(capsys.readouterr().out)
    assert 0.5 <= cal['theta_fp_eq_fn'] <= 3.0
    assert main(['similarity', '--real', str(csv[0]), '--sim', str(csv[0]), '--json']) == 0
    doc = json.loads(capsys.readouterr().out)
    assert abs(doc['r_time_between_samples'] - 1.0) < 1e-12   # the same samples both sides
    assert main(['export', '--from', str(csv[0]), '--format', 'webots', '--world', str(world),
                 '--out', str(tmp_path / 'wb')]) == 0
    a, b = load_records(csv[0]), load_records(tmp_path / 'wb' / 'Instance_0')
    _same_samples(a, b, obs=False, y_atol=1e-15)


def _frames_csv(path):
    # robot 1: frames every 0.25 s; samples at t = 0, 3, 6.25 (Sense Time 100, 1105, 2110);
    # it moves 0.01 m per frame (0.04 m/s) for the first 8 frames of each cycle
    rows, x = [], 0.1
    sample_at = {0: 100, 12: 1105, 25: 2110}
    for k in range(26):
        t = 0.25 * k
        cyc = k if k < 12 else (k - 12 if k < 25 else 0)
        if 0 < cyc <= 8:
            x += 0.01
        e = 1.0 if k in sample_at else None
        st = sample_at.get(k)
        rows.append([t, 1, 7, x, 0.5, e, None, None, None, None, None, None, None, st])
    df = pd.DataFrame(rows, columns=['Timestamp', 'ROV Number', 'Marker ID', 'X Meter',
                                     'Y Meter', 'Energy', 'Alpha', 'Beta', 'Belief', 'd_f',
                                     'Swarm Send', 'Swarm Recv', 'Collision Time',
                                     'Sense Time'])
    df.to_csv(path, na_rep='None')
    return path


def test_cycles_by_hand(tmp_path):
    from swarm_analysis.core.physical import read_frames
    c = cycles(read_frames(_frames_csv(tmp_path / 'f.csv')))
    assert c['gap_s'].tolist() == [3.0, 3.25]
    assert c['sense_ms'].tolist() == [1005.0, 1005.0]
    np.testing.assert_allclose(c['moving_s'], [2.0, 2.0])
    np.testing.assert_allclose(c['speed_mps'], [0.04, 0.04])
    # the cycle: gaps within two frames of the median, averaged; the 9 s one left out
    assert _cycle_s(np.array([2.9, 3.1, 3.1, 9.0]), 0.2) == (2.9 + 3.1 + 3.1) / 3
    r = fit_physical([tmp_path / 'f.csv'], boot=20)
    assert r['fitted']['pause_ms']['value'] == 1005.0
    assert r['fitted']['tau_ms']['value'] == 1000 * 3.125 - 1005.0
    assert r['fitted']['frame_s']['value'] == 0.25


def test_frame_grid():
    np.testing.assert_allclose(on_frame_grid(np.array([0.0, 0.1, 0.22, 0.23]), 0.22, 0.0),
                               [0.0, 0.22, 0.22, 0.44])


def test_edge_report_by_hand():
    # still tile col 1 / vibrating col 2: x = 0.39 and 0.41 are 1 cm from the edge,
    # x = 0.1 and 0.9 lie >= 5 cm from it
    x = np.array([0.39, 0.41, 0.1, 0.9])
    real = SampleRecords.from_columns(robot=np.ones(4, int), t=np.arange(4.0), x=x,
                                      y=np.full(4, 0.5), energy=np.array([2.0, 1.0, 0.5, 3.0]))
    sim = SampleRecords.from_columns(robot=np.ones(4, int), t=np.arange(4.0), x=x,
                                     y=np.full(4, 0.5), energy=np.array([0.5, 2.5, 2.0, 3.0]))
    e = edge_report(real, sim, WORLD, 1.5, 1.5)
    # real: near both wrong (2.0 on still, 1.0 on vibrating), far both right
    assert e['real'] == {'error_near': 1.0, 'error_far': 0.0, 'n_near': 2, 'n_far': 2}
    # sim: near both right, far: 2.0 on still is wrong
    assert e['sim'] == {'error_near': 0.0, 'error_far': 0.5, 'n_near': 2, 'n_far': 2}
    assert e['ks_vibrating_near']['median_real'] == 1.0
    assert e['ks_vibrating_near']['median_sim'] == 2.5
