"""Tests of theta_E calibration (swarm_analysis.core.calibration, calibrate-threshold)."""

import json

import numpy as np
import pandas as pd
import pytest
from scipy.stats import mannwhitneyu

from swarm_analysis.cli import main
from swarm_analysis.core.calibration import (
    calibrate,
    distance_to_edge,
    distance_to_other_type,
    sweep_threshold,
    theta_fp_eq_fn,
    theta_fp_eq_fn_interp,
    theta_min_fill_error,
    threshold_grid,
)
from swarm_analysis.core.data import real_calibration_dir
from swarm_analysis.core.realdata import SampleRecords, write_records

DATA = real_calibration_dir()


def real_samples():
    """Energies and positions of CAL_1 + CAL_2 read with pandas (not with the code under test)."""
    frames = [pd.read_csv(DATA / f'CAL_{i}.csv', na_values=['None']) for i in (1, 2)]
    df = pd.concat(frames)
    df = df[df['Energy'].notna()]
    world = set()
    for line in (DATA / 'world.txt').read_text().splitlines():
        line = line.split('#')[0].strip()
        if line:
            c, r = map(int, line.split(','))
            world.add((c, r))
    return df, world


def test_row_convention_separates_energies_only_one_way():
    """README: rows from the largest-y edge separate the tile types; rows from y = 0 do not."""
    df, world = real_samples()
    e = df['Energy'].to_numpy()
    col = np.clip(np.floor(df['X Meter'].to_numpy() / 0.2), 0, 4).astype(int)
    fy = np.clip(np.floor(df['Y Meter'].to_numpy() / 0.2), 0, 4).astype(int)
    vib = np.array([(c, 4 - r) in world for c, r in zip(col, fy)])
    vib_y0 = np.array([(c, r) in world for c, r in zip(col, fy)])
    auc = mannwhitneyu(e[vib], e[~vib]).statistic / (vib.sum() * (~vib).sum())
    auc0 = mannwhitneyu(e[vib_y0], e[~vib_y0]).statistic / (vib_y0.sum() * (~vib_y0).sum())
    assert auc > 0.85 and np.median(e[vib]) > 2.5 * np.median(e[~vib])
    assert auc0 < 0.6 and np.median(e[vib_y0]) < np.median(e[~vib_y0])


def test_threshold_grid():
    g = threshold_grid(1.0, 1.1, 0.025)
    assert g.tolist() == [1.0, 1.025, 1.05, 1.075, 1.1]
    assert threshold_grid().size == 101
    with pytest.raises(ValueError, match='step=0'):
        threshold_grid(1, 2, 0)


def test_sweep_hand_counts():
    # energies and tile types by hand; obs = E > theta
    e = np.array([0.5, 1.0, 1.6, 2.0, 1.2, 3.0])
    vib = np.array([False, False, False, True, True, True])
    s = sweep_threshold(e, vib, f_star=0.5, thetas=np.array([1.0, 1.5, 2.5]))
    # theta 1.0: pos = [0,0,1,1,1,1] -> FP 1 (1.6), FN 0; f = 4/6
    # theta 1.5: pos = [0,0,1,1,0,1] -> FP 1, FN 1 (1.2); f = 3/6
    # theta 2.5: pos = [0,0,0,0,0,1] -> FP 0, FN 2; f = 1/6
    assert s.fp.tolist() == [1, 1, 0] and s.fn.tolist() == [0, 1, 2]
    np.testing.assert_allclose(s.fill_error, [1 / 6, 0.0, 1 / 3])
    assert theta_fp_eq_fn(s) == 1.5 and theta_min_fill_error(s) == 1.5
    # E equal to theta is a 0 (the robot's rule is E > theta)
    s = sweep_threshold(np.array([1.5]), np.array([True]), 0.5, np.array([1.5]))
    assert s.fn.tolist() == [1]
    # NaN energies are left out
    s = sweep_threshold(np.array([np.nan, 2.0]), np.array([True, True]), 1.0, np.array([1.0]))
    assert s.n == 1


def test_planted_threshold_is_found():
    """Still tiles below 1.49, vibrating above 1.51: only theta = 1.5 on the grid is error-free."""
    rng = np.random.default_rng(7)
    n = 2000
    vib = np.arange(n) < 960  # sample fill 0.48 = f*
    e = np.where(vib, rng.uniform(1.51, 3.0, n), rng.uniform(0.2, 1.49, n))
    s = sweep_threshold(e, vib, f_star=0.48)
    assert theta_fp_eq_fn(s) == 1.5 and theta_min_fill_error(s) == 1.5
    i = int(np.flatnonzero(s.theta == 1.5)[0])
    assert s.fp[i] == 0 and s.fn[i] == 0 and s.fill_error[i] < 1e-12


def test_overlapping_planted_crossing():
    """Still E on a uniform lattice in (0, 2), vibrating in (1, 3), equal counts.

    FP(theta) = n (2 - theta) / 2 and FN(theta) = n (theta - 1) / 2 on [1, 2]: equal at 1.5.
    """
    n = 800
    still = (np.arange(n) + 0.5) * 2.0 / n
    vib_e = 1.0 + still
    e = np.concatenate([still, vib_e])
    vib = np.r_[np.zeros(n, bool), np.ones(n, bool)]
    s = sweep_threshold(e, vib, f_star=0.5, thetas=threshold_grid(1.0, 2.0, 0.025))
    np.testing.assert_array_equal(s.fp, np.round(n * (2 - s.theta) / 2).astype(int))
    np.testing.assert_array_equal(s.fn, np.round(n * (s.theta - 1) / 2).astype(int))
    assert theta_fp_eq_fn(s) == 1.5
    assert theta_fp_eq_fn_interp(s) == pytest.approx(1.5)


def test_distances_by_hand():
    world = np.zeros((5, 5), bool)
    world[4, 0] = True  # the bottom-left tile [0, 0.2] x [0, 0.2] vibrates
    d = distance_to_other_type([0.1, 0.3, 0.19, 0.5], [0.1, 0.3, 0.05, 0.05], world)
    np.testing.assert_allclose(d, [0.1, np.hypot(0.1, 0.1), 0.01, 0.3])
    np.testing.assert_allclose(distance_to_edge([0.1, 0.39, 0.01], [0.1, 0.5, 0.5]),
                               [0.1, 0.01, 0.1])
    assert np.all(np.isinf(distance_to_other_type([0.5], [0.5], np.zeros((5, 5), bool))))


def planted_records(theta0=1.5, n=1500, seed=3):
    """Samples uniformly over the real world's arena, energy split at theta0 by tile type."""
    world = np.zeros((5, 5), bool)
    world[[0, 0, 1, 1, 2, 2, 2, 3, 3, 3, 4, 4], [1, 3, 0, 3, 0, 2, 4, 1, 2, 4, 0, 3]] = True
    rng = np.random.default_rng(seed)
    x, y = rng.uniform(0, 1, n), rng.uniform(0, 1, n)
    col = np.minimum((x / 0.2).astype(int), 4)
    row = 4 - np.minimum((y / 0.2).astype(int), 4)
    vib = world[row, col]
    e = np.where(vib, rng.uniform(theta0 + 0.01, 3.0, n), rng.uniform(0.2, theta0 - 0.01, n))
    rec = SampleRecords.from_columns(run=np.zeros(n), robot=np.arange(n) % 5,
                                     t=np.arange(n) * 3.0, x=x, y=y, energy=e,
                                     run_names=('planted',))
    return rec, world, vib


def test_calibrate_maps_and_bands():
    rec, world, vib = planted_records()
    r = calibrate(rec, world, map_theta=1.0)
    assert r.theta_fp_eq_fn == 1.5
    # at theta 1.0 the false positives are the still samples with E > 1.0, on still tiles only
    fp = (rec.energy > 1.0) & ~vib
    assert r.maps.fp_tiles.sum() == fp.sum() and r.maps.fn_tiles.sum() == 0
    assert np.all(r.maps.fp_tiles[world] == 0)
    assert r.maps.fp_fine.sum() == fp.sum() and r.maps.samples_tiles.sum() == len(rec)
    assert sum(b['fp'] for b in r.edge_bands) == fp.sum()
    assert r.row_convention['auc'] == 1.0
    d = r.to_dict()
    assert d['theta_fp_eq_fn'] == 1.5 and len(d['sweep']) == 101


def test_cli_planted_threshold(tmp_path, capsys):
    rec, world, vib = planted_records()
    data = write_records(rec, tmp_path / 'planted.csv')
    wfile = tmp_path / 'world.txt'
    wfile.write_text(''.join(f'{c},{r}\n' for r, c in zip(*np.nonzero(world))))
    out = tmp_path / 'out'
    # f* = the samples' own share on vibrating tiles, so the fill error vanishes at 1.5 too
    assert main(['calibrate-threshold', '--data', str(data), '--world', str(wfile), '--json',
                 '--out', str(out), '--f-star', repr(float(vib.mean()))]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc['theta_fp_eq_fn'] == 1.5 and doc['theta_min_fill_error'] == 1.5
    assert doc['at_theta_fp_eq_fn']['fp'] == 0 and doc['at_theta_fp_eq_fn']['fn'] == 0
    assert {r['theta'] for r in doc['sweep']} >= {0.5, 1.5, 3.0}
    for name in ('calibration_sweep', 'calibration_maps', 'energy_by_tile_type'):
        assert (out / f'{name}.png').stat().st_size > 0 and (out / f'{name}.pdf').exists()
    json.loads((out / 'calibration.json').read_text())
    assert (out / 'sweep.csv').read_text().startswith('theta,fp,fn')
    # errors come back as exit code 2 with a message
    assert main(['calibrate-threshold', '--data', str(tmp_path / 'nope.csv'), '--world',
                 str(wfile)]) == 2


def test_cli_real_runs(capsys):
    """On CAL_1 + CAL_2 the reported thetas are the grid optima, checked with pandas counts."""
    assert main(['calibrate-threshold', '--data', str(DATA / 'CAL_1.csv'), '--data',
                 str(DATA / 'CAL_2.csv'), '--world', str(DATA / 'world.txt'), '--json']) == 0
    doc = json.loads(capsys.readouterr().out)
    df, world = real_samples()
    e = df['Energy'].to_numpy()
    col = np.clip(np.floor(df['X Meter'].to_numpy() / 0.2), 0, 4).astype(int)
    row = 4 - np.clip(np.floor(df['Y Meter'].to_numpy() / 0.2), 0, 4).astype(int)
    vib = np.array([(c, r) in world for c, r in zip(col, row)])
    grid = np.round(0.5 + 0.025 * np.arange(101), 10)
    fp = np.array([((e > t) & ~vib).sum() for t in grid])
    fn = np.array([((e <= t) & vib).sum() for t in grid])
    ferr = np.abs(np.array([(e > t).mean() for t in grid]) - 12 / 25)
    i = int(np.flatnonzero(grid == doc['theta_fp_eq_fn'])[0])
    assert abs(fp[i] - fn[i]) == np.abs(fp - fn).min()
    assert doc['at_theta_fp_eq_fn']['fp'] == fp[i] and doc['at_theta_fp_eq_fn']['fn'] == fn[i]
    j = int(np.flatnonzero(grid == doc['theta_min_fill_error'])[0])
    assert ferr[j] == ferr.min()
    assert doc['n_samples'] == len(e) and doc['row_convention']['auc'] > 0.85
