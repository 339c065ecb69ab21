"""Fit the ``accelerometer`` sensor model to the real swarm's energies (issue #4 item 4).

    PYTHONPATH=src/swarm_robot:src/swarm_sim:src/swarm_analysis \\
        .venv/bin/python benchmarks/fit_accel_model.py [--data-dir DIR] [--out DIR]
        [--write-yaml] [--write-docs] [--reps 3] [--seed 20240607]

What it does:

1. Reads CAL_1 and CAL_2 (every vibration sample: energy, tracked position) and world.txt, and
   joins each sample with its tile type and its distance to the nearest tile of the other type.
2. Simulates ``--reps`` windows at every real sample position (uniform random heading: the CSV
   has none) with ``swarm_sim.core.sensors`` (synthetic accelerometer -> the robot core's
   high-pass + RMS), and fits the five free constants (vib_amp_mps2, vib_sigma_log, bg_amp_mps2,
   bg_sigma_log, pos_sigma_m) by Nelder-Mead on a quantile loss: squared differences of the
   5 %, 10 %, ..., 95 % quantiles of log E, real vs simulated, per group (tile type x band of
   distance to the other type), weighted by the group's share of samples. The variates are
   drawn once (common random numbers), so the loss is a deterministic function of the
   constants. noise_mps2, motor_hz, the contact geometry and the quantisation stay fixed (see
   docs/sensor-model.md).
3. Reports two-sample KS statistics (scipy.stats.ks_2samp) of simulated vs real energies per
   tile type and per distance band, for the fitted model and for the authors' gamma model; a
   hold-out check (fit on CAL_1 only, KS on CAL_2); and FP / FN at theta_E of the simulated
   samples beside the real ones.
4. ``--write-yaml`` writes src/swarm_sim/swarm_sim/core/accel_model.yaml; ``--write-docs``
   replaces the block between the fit markers in docs/sensor-model.md; results JSON goes to
   ``--out`` (default out/fit_accel_model).

Takes 1-2 minutes on the 2-core dev machine (one core).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path
import sys
import time

import numpy as np
from scipy.optimize import minimize
from scipy.stats import ks_2samp
import yaml

from swarm_analysis.core.calibration import (
    DEFAULT_BANDS_M,
    distance_to_other_type,
    sweep_threshold,
    theta_fp_eq_fn,
)
from swarm_analysis.core.realdata import concat, read_real_csv, read_world, vibrating
from swarm_robot.core.params import SensingParams
from swarm_robot.core.rng import Streams
from swarm_sim.core import sensors
from swarm_sim.core.kernels import ACCEL_DRAWS

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_DATA = ROOT / 'data' / 'real-calibration'
YAML_PATH = ROOT / 'src/swarm_sim/swarm_sim/core/accel_model.yaml'
DOC_PATH = ROOT / 'docs/sensor-model.md'
BEGIN, END = '<!-- fit-results:begin -->', '<!-- fit-results:end -->'
FREE = ('vib_amp_mps2', 'vib_sigma_log', 'bg_amp_mps2', 'bg_sigma_log', 'pos_sigma_m',
        'edge_max_weight')
QUANTILES = np.arange(0.05, 0.951, 0.05)
FIT_BANDS = (0.0, 0.01, 0.02, 0.03, 0.05, np.inf)


def load(data_dir: Path, names):
    world = read_world(data_dir / 'world.txt')
    rec = concat([read_real_csv(data_dir / f'{n}.csv') for n in names])
    vib = vibrating(rec, world)
    d = distance_to_other_type(rec.x, rec.y, world)
    return world, rec, vib, d


class Simulator:
    """Energies at fixed poses from fixed variates, for any constants (CRN)."""

    def __init__(self, rec, world, reps: int, seed: int, sensing: SensingParams):
        self.sensing = sensing
        k = len(rec) * reps
        rng = np.random.default_rng(seed)
        self.xy = np.tile(np.stack([rec.x, rec.y], axis=1), (reps, 1))
        self.heading = rng.uniform(-np.pi, np.pi, k)
        self.u = rng.random((k, ACCEL_DRAWS))
        self.grid = sensors.pattern_grid(world, world.shape[0])
        self.trial = np.zeros(k, dtype=np.int64)
        self.reps = reps

    def energy(self, params: sensors.AccelModelParams) -> np.ndarray:
        e, *_ = sensors.accel_from_uniforms(self.xy, self.heading, self.grid, self.trial,
                                            self.u, sensors.accel_vector(params, self.sensing))
        return e


def groups(vib, d, bands=FIT_BANDS):
    out = []
    for v in (True, False):
        for lo, hi in zip(bands[:-1], bands[1:]):
            m = (vib == v) & (d >= lo) & (d < hi)
            if m.sum() >= 20:
                out.append((v, lo, hi, m))
    return out


def make_loss(sim: Simulator, e_real, vib, d, base: sensors.AccelModelParams):
    gs = groups(vib, d)
    n = sum(m.sum() for *_, m in gs)
    targets = [(m.sum() / n, np.quantile(np.log(e_real[m]), QUANTILES), np.tile(m, sim.reps))
               for *_, m in gs]

    def unpack(z):
        va, vs, ba, bs, ps, em = z
        return dataclasses.replace(base, vib_amp_mps2=float(np.exp(va)),
                                   vib_sigma_log=float(abs(vs)),
                                   bg_amp_mps2=float(np.exp(ba)), bg_sigma_log=float(abs(bs)),
                                   pos_sigma_m=float(min(abs(ps), 0.1)),
                                   edge_max_weight=float(min(abs(em), 1.0)))

    def loss(z):
        try:
            p = unpack(z)
        except ValueError:
            return 1e6
        e = np.log(np.maximum(sim.energy(p), 1e-9))
        return float(sum(w * np.mean((np.quantile(e[ms], QUANTILES) - q) ** 2)
                         for w, q, ms in targets))

    return loss, unpack


def fit(sim, e_real, vib, d, base, maxiter: int):
    loss, unpack = make_loss(sim, e_real, vib, d, base)
    z0 = np.array([np.log(base.vib_amp_mps2), base.vib_sigma_log, np.log(base.bg_amp_mps2),
                   base.bg_sigma_log, base.pos_sigma_m, base.edge_max_weight])
    nfev = 0
    for _ in range(2):  # one restart from the first optimum, with a fresh simplex
        simplex = np.vstack([z0, z0 + np.diag([0.2, 0.1, 0.2, 0.1, 0.004, 0.2])])
        res = minimize(loss, z0, method='Nelder-Mead',
                       options={'maxiter': maxiter, 'xatol': 1e-3, 'fatol': 1e-6,
                                'initial_simplex': simplex})
        z0, nfev = res.x, nfev + int(res.nfev)
    return unpack(res.x), float(res.fun), nfev


def ks_table(e_sim, vib_sim, d_sim, e_real, vib, d, bands=DEFAULT_BANDS_M):
    """KS statistic and p-value per tile type, overall and per band."""
    rows = []
    for v, name in ((True, 'vibrating'), (False, 'still')):
        for lo, hi in [(0.0, np.inf)] + list(zip(bands[:-1], bands[1:])):
            mr = (vib == v) & (d >= lo) & (d < hi)
            ms = (vib_sim == v) & (d_sim >= lo) & (d_sim < hi)
            if mr.sum() < 5:
                continue
            r = ks_2samp(e_sim[ms], e_real[mr])
            rows.append({'tile': name, 'd_lo_m': lo, 'd_hi_m': hi, 'n_real': int(mr.sum()),
                         'n_sim': int(ms.sum()), 'ks': float(r.statistic),
                         'p': float(r.pvalue),
                         'median_real': float(np.median(e_real[mr])),
                         'median_sim': float(np.median(e_sim[ms]))})
    return rows


def gamma_energies(rec, world, reps: int, seed: int):
    k = len(rec) * reps
    streams = Streams.from_seed(seed, k)
    xy = np.tile(np.stack([rec.x, rec.y], axis=1), (reps, 1))
    _, e = sensors.GammaSensor().observe(xy, np.zeros(k), world, None, streams, np.arange(k))
    return e


def fp_fn(e, vib, theta):
    s = sweep_threshold(e, vib, 0.48, np.array([theta]))
    return {'theta': theta, 'fp_rate': float(s.fp[0] / (~vib).sum()),
            'fn_rate': float(s.fn[0] / vib.sum())}


def fmt_band(lo, hi):
    if lo == 0 and hi == np.inf:
        return 'all'
    return f'{lo * 100:.0f}-{hi * 100:.0f} cm' if hi != np.inf else f'>= {lo * 100:.0f} cm'


def docs_block(res) -> str:
    p = res['params']
    lines = [BEGIN, '', f'Fit run: `benchmarks/fit_accel_model.py` ({res["n_real"]} real samples '
             f'of {", ".join(res["runs"])}, {res["reps"]} simulated windows per sample, seed '
             f'{res["seed"]}, {res["nfev"]} loss evaluations, loss {res["loss"]:.4f}).', '',
             '| constant | fitted value |', '|---|---|']
    for k in FREE:
        lines.append(f'| `{k}` | {p[k]:.4g} |')
    lines += ['', 'Two-sample KS statistic, simulated vs real energies (n real / n simulated; '
              'medians in m/s^2). "Band" = distance of the sample to the nearest tile of the '
              'other type.', '',
              '| tile | band | n real | accelerometer KS | median real / sim | gamma KS | '
              'gamma median |', '|---|---|---|---|---|---|---|']
    for a, g in zip(res['ks_accel'], res['ks_gamma']):
        lines.append(f'| {a["tile"]} | {fmt_band(a["d_lo_m"], a["d_hi_m"])} | {a["n_real"]} | '
                     f'{a["ks"]:.3f} | {a["median_real"]:.2f} / {a["median_sim"]:.2f} | '
                     f'{g["ks"]:.3f} | {g["median_sim"]:.2f} |')
    h = res['holdout']
    lines += ['', f'Hold-out: fitted on {h["fit_on"]} only, KS on {h["test_on"]}: '
              + ', '.join(f'{r["tile"]} {r["ks"]:.3f}' for r in h['ks'] if r['d_hi_m'] == np.inf
                          and r['d_lo_m'] == 0) + '.', '']
    t = res['fp_fn']
    lines += [f"False observations at the real data's FP = FN threshold theta_E = "
              f'{t["real"]["theta"]:.3f}: real FP rate {t["real"]["fp_rate"]:.3f}, FN rate '
              f'{t["real"]["fn_rate"]:.3f}; accelerometer model {t["accel"]["fp_rate"]:.3f} / '
              f'{t["accel"]["fn_rate"]:.3f}; gamma model {t["gamma"]["fp_rate"]:.3f} / '
              f'{t["gamma"]["fn_rate"]:.3f}. The accelerometer model\'s own FP = FN threshold: '
              f'{t["accel_theta_fp_eq_fn"]:.3f}.', '', END]
    return '\n'.join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--data-dir', type=Path, default=DEFAULT_DATA)
    ap.add_argument('--out', type=Path, default=ROOT / 'out/fit_accel_model')
    ap.add_argument('--reps', type=int, default=3)
    ap.add_argument('--seed', type=int, default=20240607)
    ap.add_argument('--maxiter', type=int, default=400)
    ap.add_argument('--write-yaml', action='store_true')
    ap.add_argument('--write-docs', action='store_true')
    args = ap.parse_args(argv)
    sensing = SensingParams()
    base = sensors.AccelModelParams()
    t0 = time.perf_counter()

    names = ('CAL_1', 'CAL_2')
    world, rec, vib, d = load(args.data_dir, names)
    e_real = rec.energy
    sim = Simulator(rec, world, args.reps, args.seed, sensing)
    params, loss, nfev = fit(sim, e_real, vib, d, base, args.maxiter)
    print(f'fit: {params} loss {loss:.5f} nfev {nfev} ({time.perf_counter() - t0:.0f} s)',
          file=sys.stderr)

    # evaluation on fresh variates (not the ones of the fit)
    ev = Simulator(rec, world, 10, args.seed + 1, sensing)
    e_sim = ev.energy(params)
    vib_s, d_s = np.tile(vib, 10), np.tile(d, 10)
    e_gam = gamma_energies(rec, world, 10, args.seed + 2)
    ks_a = ks_table(e_sim, vib_s, d_s, e_real, vib, d)
    ks_g = ks_table(e_gam, vib_s, d_s, e_real, vib, d)

    # hold-out: fit on CAL_1, test on CAL_2
    w1, r1, v1, d1 = load(args.data_dir, ('CAL_1',))
    w2, r2, v2, d2 = load(args.data_dir, ('CAL_2',))
    p1, _, _ = fit(Simulator(r1, w1, args.reps, args.seed, sensing), r1.energy, v1, d1, base,
                   args.maxiter)
    e2 = Simulator(r2, w2, 10, args.seed + 3, sensing).energy(p1)
    ks_h = ks_table(e2, np.tile(v2, 10), np.tile(d2, 10), r2.energy, v2, d2)

    s_real = sweep_threshold(e_real, vib, float(world.mean()))
    th = theta_fp_eq_fn(s_real)
    s_sim = sweep_threshold(e_sim, vib_s, float(world.mean()))
    res = {'params': params.to_dict(), 'free': list(FREE), 'loss': loss, 'nfev': nfev,
           'runs': list(names), 'n_real': len(rec), 'reps': args.reps, 'seed': args.seed,
           'ks_accel': ks_a, 'ks_gamma': ks_g,
           'holdout': {'fit_on': 'CAL_1', 'test_on': 'CAL_2', 'params': p1.to_dict(),
                       'ks': ks_h},
           'fp_fn': {'real': fp_fn(e_real, vib, th), 'accel': fp_fn(e_sim, vib_s, th),
                     'gamma': fp_fn(e_gam, vib_s, th),
                     'accel_theta_fp_eq_fn': theta_fp_eq_fn(s_sim)},
           'seconds': time.perf_counter() - t0}
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / 'fit_results.json').write_text(
        json.dumps(res, indent=1, default=lambda o: None).replace('Infinity', 'null') + '\n')
    block = docs_block(res)
    print(block)
    if args.write_yaml:
        doc = {'model': 'accelerometer',
               'fitted_by': 'benchmarks/fit_accel_model.py',
               'data': [f'{n}.csv' for n in names], 'n_samples': len(rec),
               'free': list(FREE), 'loss': round(loss, 6),
               'ks_all': {r['tile']: round(r['ks'], 4) for r in ks_a
                          if r['d_lo_m'] == 0 and r['d_hi_m'] == np.inf},
               'params': {k: float(f'{v:.6g}') for k, v in params.to_dict().items()}}
        YAML_PATH.write_text('# Fitted constants of the accelerometer sensor model '
                             '(docs/sensor-model.md).\n# Written by '
                             'benchmarks/fit_accel_model.py --write-yaml; edit by re-running '
                             'it.\n'
                             + yaml.safe_dump(doc, sort_keys=False))
        print(f'wrote {YAML_PATH}', file=sys.stderr)
    if args.write_docs:
        text = DOC_PATH.read_text()
        if BEGIN not in text or END not in text:
            raise SystemExit(f'{DOC_PATH}: fit markers missing')
        a, b = text.index(BEGIN), text.index(END) + len(END)
        DOC_PATH.write_text(text[:a] + block + text[b:])
        print(f'updated {DOC_PATH}', file=sys.stderr)
    print(f'done in {time.perf_counter() - t0:.0f} s', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
