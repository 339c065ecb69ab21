"""Tests of the sim-vs-real similarity measures (swarm_analysis.core.similarity, CLI)."""

import json

import numpy as np
import pandas as pd
import pytest

from swarm_analysis.cli import main
from swarm_analysis.core.data import real_calibration_dir
from swarm_analysis.core.realdata import load_records, read_real_csv, SampleRecords, write_records
from swarm_analysis.core.similarity import (
    bin_edges,
    compare,
    consecutive_gaps,
    histogram_prob,
    pearson_r,
    tile_distribution,
)

DATA = real_calibration_dir()


def walk_records(seed, n_robots=5, n=300, run_names=('a',)):
    """Random sample sequences: gaps ~ U(2, 6) s, steps ~ N(0, 0.07 m) clipped to the arena."""
    rng = np.random.default_rng(seed)
    cols = {k: [] for k in ('robot', 't', 'x', 'y')}
    for r in range(n_robots):
        t = np.cumsum(rng.uniform(2, 6, n))
        xy = np.clip(np.cumsum(rng.normal(0, 0.07, (n, 2)), axis=0) % 2.0, 0, 2.0)
        xy = np.where(xy > 1.0, 2.0 - xy, xy)  # reflect into [0, 1]
        cols['robot'].append(np.full(n, r))
        cols['t'].append(t)
        cols['x'].append(xy[:, 0])
        cols['y'].append(xy[:, 1])
    return SampleRecords.from_columns(run_names=run_names,
                                      **{k: np.concatenate(v) for k, v in cols.items()})


def test_identical_runs_give_r_one():
    rec = walk_records(1)
    res = compare(rec, rec)
    assert res.r_tiles == pytest.approx(1.0)
    assert res.r_time == pytest.approx(1.0)
    assert res.r_dist == pytest.approx(1.0)
    assert res.r_wall == pytest.approx(1.0)


def test_different_walks_correlate_less():
    a = walk_records(1)
    b = SampleRecords.from_columns(robot=a.robot, t=a.t * 2.5, x=a.x, y=a.y)
    res = compare(a, b)  # same positions, gaps 2.5 times longer
    assert res.r_tiles == pytest.approx(1.0)
    assert res.r_time < 0.5


def test_tile_distribution_and_gaps_by_hand():
    # robot 0 at t 0, 3, 7 and robot 1 at t 1, 2, interleaved in the input
    rec = SampleRecords.from_columns(robot=[0, 1, 0, 1, 0], t=[0.0, 1.0, 3.0, 2.0, 7.0],
                                     x=[0.1, 0.1, 0.1, 0.5, 0.4], y=[0.1, 0.9, 0.4, 0.9, 0.4])
    d = tile_distribution(rec)
    expected = np.zeros(25)
    expected[4 * 5 + 0] = 1 / 5   # (0.1, 0.1): col 0, row 4
    expected[0 * 5 + 0] = 1 / 5   # (0.1, 0.9): col 0, row 0
    expected[2 * 5 + 0] = 1 / 5   # (0.1, 0.4): col 0, row 2
    expected[0 * 5 + 2] = 1 / 5   # (0.5, 0.9): col 2, row 0
    expected[2 * 5 + 2] = 1 / 5   # (0.4, 0.4): col 2, row 2
    np.testing.assert_allclose(d, expected)
    dt, dd = consecutive_gaps(rec)
    np.testing.assert_allclose(np.sort(dt), [1.0, 3.0, 4.0])
    np.testing.assert_allclose(np.sort(dd), [0.3, 0.3, 0.4])


def test_gaps_do_not_cross_runs():
    rec = SampleRecords.from_columns(run=[0, 0, 1, 1], robot=[0, 0, 0, 0],
                                     t=[0.0, 1.0, 0.5, 2.5], x=[0.1] * 4, y=[0.1] * 4,
                                     run_names=('r0', 'r1'))
    dt, _ = consecutive_gaps(rec)
    np.testing.assert_allclose(np.sort(dt), [1.0, 2.0])


def test_histogram_and_pearson():
    edges = bin_edges(0.5, 2.0)
    assert edges.tolist() == [0.0, 0.5, 1.0, 1.5, 2.0]
    p, outside = histogram_prob([0.1, 0.6, 0.7, 1.9, 5.0], edges)
    np.testing.assert_allclose(p, [0.2, 0.4, 0.0, 0.2])
    assert outside == 1
    a, b = np.array([1.0, 2.0, 4.0, 3.0]), np.array([2.0, 1.0, 5.0, 3.5])
    assert pearson_r(a, b) == pytest.approx(np.corrcoef(a, b)[0, 1])
    assert np.isnan(pearson_r(a, np.ones(4)))
    with pytest.raises(ValueError, match='bin_width=0'):
        bin_edges(0, 1)


def test_cli_similarity(tmp_path, capsys):
    a = write_records(walk_records(1), tmp_path / 'a.csv')
    b = write_records(walk_records(2), tmp_path / 'b.parquet')
    out = tmp_path / 'out'
    assert main(['similarity', '--real', str(a), '--sim', str(a), '--json']) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc['r_tiles'] == pytest.approx(1.0) and doc['r_time_between_samples'] == \
        pytest.approx(1.0) and doc['r_distance_between_samples'] == pytest.approx(1.0)
    assert main(['similarity', '--real', str(a), '--sim', str(b), '--out', str(out)]) == 0
    capsys.readouterr()
    for name in ('similarity_tiles', 'similarity_gaps'):
        assert (out / f'{name}.png').exists() and (out / f'{name}.pdf').exists()
    assert 0.5 < json.loads((out / 'similarity.json').read_text())['r_time_between_samples']
    assert main(['similarity', '--real', str(a), '--simulate']) == 2
    assert '--world' in capsys.readouterr().err
    assert main(['similarity', '--real', str(a)]) == 2


def test_cli_simulate_calibration_runs(tmp_path, capsys):
    """The batch engine's samples: gaps = tau (the paper preset: pause and collision avoidance
    inside tau)."""
    a = write_records(walk_records(1), tmp_path / 'a.csv')
    world = tmp_path / 'world.txt'
    world.write_text('1,0\n3,0\n0,1\n')
    saved = tmp_path / 'sim.csv'
    assert main(['similarity', '--real', str(a), '--simulate', '--world', str(world),
                 '--trials', '1', '--t-end', '120', '--sensor', 'ideal', '--set', 'tau_ms=2000',
                 '--set', 'pause_ms=1000', '--save-sim', str(saved), '--json']) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc['inputs']['simulated']['params']['tau_ms'] == 2000
    sim = load_records(saved)
    dt, _ = consecutive_gaps(sim)
    assert (sim.robot.min(), sim.robot.max()) == (1, 5) and dt.size > 100  # numbered as real
    # every tau = 2 s on the robot's clock, on the 0.05 s step grid (first step > tau)
    assert np.all((dt > 1.99) & (dt < 2.11))
    assert set(np.unique(sim.obs)) <= {0, 1}


def _pandas_side(path):
    """Tile shares, gap and wall-distance histograms of one real run, with pandas and numpy."""
    df = pd.read_csv(path, na_values=['None'])
    df = df[df['Energy'].notna()].sort_values(['ROV Number', 'Timestamp'], kind='stable')
    x, y = df['X Meter'].to_numpy(), df['Y Meter'].to_numpy()
    col = np.clip(np.floor(x / 0.2), 0, 4).astype(int)
    row = 4 - np.clip(np.floor(y / 0.2), 0, 4).astype(int)
    tiles = np.bincount(row * 5 + col, minlength=25) / len(df)
    g = df.groupby('ROV Number')
    dt = g['Timestamp'].diff().dropna().to_numpy()
    dd = np.hypot(g['X Meter'].diff(), g['Y Meter'].diff()).dropna().to_numpy()
    wall = np.minimum.reduce([x, 1 - x, y, 1 - y])

    def hist(v, n, per_unit):
        # edges i / per_unit: correctly rounded, so a value on an edge falls as decimals say
        return np.histogram(v, bins=np.arange(n + 1) / per_unit)[0] / v.size

    # 0.5 s bins to 15 s, 0.01 m bins to 0.30 m, 0.025 m bins to 0.5 m
    return tiles, hist(dt, 30, 2), hist(dd, 30, 100), hist(wall, 20, 40), dt.size


def test_two_real_runs_compared_as_pandas_and_numpy_compute_it():
    """CAL_1 vs CAL_2: each r equals Pearson's r (numpy corrcoef) of histograms made by pandas.

    The values are the documented ones (module docstring): tile shares uncorrelated between two
    real runs (|r| < 0.1, counting noise on a near-uniform share), the gap and wall-distance
    histograms strongly correlated (r > 0.9).
    """
    res = compare(read_real_csv(DATA / 'CAL_1.csv'), read_real_csv(DATA / 'CAL_2.csv'))
    one, two = _pandas_side(DATA / 'CAL_1.csv'), _pandas_side(DATA / 'CAL_2.csv')
    want = [np.corrcoef(a, b)[0, 1] for a, b in zip(one[:4], two[:4])]
    assert [res.r_tiles, res.r_time, res.r_dist, res.r_wall] == pytest.approx(want, abs=1e-9)
    assert res.counts['gaps_real'] == one[4] and res.counts['gaps_sim'] == two[4]
    assert abs(res.r_tiles) < 0.1
    assert res.r_time > 0.9 and res.r_wall > 0.9
    # >= 99 % of the real gaps lie inside the default histogram ranges
    c = res.counts
    assert c['time_outside_real'] <= 0.01 * c['gaps_real']
    assert c['dist_outside_real'] <= 0.01 * c['gaps_real']
