"""A physical-robot model fitted to the real runs: timing, speed spread, tracker frame period.

From the authors' CSVs (every tracker frame, not only the sample rows), per robot and run:

- ``pause_ms``: the sensing standstill, the median increment of the robot's own ``Sense Time``
  counter (ms, wrapping at 65000 as the authors' processor unwraps it) between its samples.
- ``tau_ms``: the driving time between two samples, the regular cycle (mean of the gaps within
  two tracker frames of the median gap) minus ``pause_ms``; in the sim the pause is then
  outside tau (``pause_in_tau = false``), so a sample follows ``tau_ms`` of counted time after
  the previous pause ended.
- the speed factor r_v of each robot: the median speed of its moving frames (frame-to-frame
  speed above ``moving_mps``) over the nominal ``speed_mps``; the sim draws r_v per robot
  uniform in [``r_v_min``, ``r_v_max``], fitted by moments (mean -+ sqrt(3) sd of the robots'
  factors). The spread of one robot's per-cycle speeds around its own median is reported as
  ``per_sample_cv`` (the sim has no per-sample factor; see docs/calibration.md).
- ``frame_s``: the tracker's frame period (a run's span over its frames); the real sample times
  are tracker frame times, so the simulated ones are put on such a grid before comparing.

Each value comes with a 95 % bootstrap interval (``boot`` resamples of cycles, and for the speed
spread of robots too, with a numpy Generator from ``seed``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import numpy as np
import pandas as pd

SENSE_WRAP_MS = 65000.0
MOVING_MPS = 0.015
# the authors' per-sample speed factor: 0.8 + Gamma(shape 3.1, scale 0.095), clamped
AUTHORS_SPEED = {'loc': 0.8, 'shape': 3.1, 'scale': 0.095, 'lo': 0.9, 'hi': 1.5}


def read_frames(path: str | Path) -> pd.DataFrame:
    """Every row of a real CSV: t, robot, x, y, sample (bool: an Energy value), sense_ms."""
    df = pd.read_csv(path, na_values=['None'])
    return pd.DataFrame({'t': df['Timestamp'].astype(float), 'robot': df['ROV Number'],
                         'x': df['X Meter'].astype(float), 'y': df['Y Meter'].astype(float),
                         'sample': df['Energy'].notna(),
                         'sense_ms': df['Sense Time'].astype(float)})


def cycles(frames: pd.DataFrame, moving_mps: float = MOVING_MPS) -> pd.DataFrame:
    """One row per pair of consecutive samples of a robot: robot, gap_s, sense_ms (increment of
    the Sense Time counter), moving_s, speed_mps (distance over moving time)."""
    out = []
    for robot, g in frames.sort_values(['robot', 't'], kind='stable').groupby('robot'):
        t, x, y = g['t'].to_numpy(), g['x'].to_numpy(), g['y'].to_numpy()
        dt = np.diff(t)
        dd = np.hypot(np.diff(x), np.diff(y))
        moving = dd > moving_mps * np.maximum(dt, 1e-9)
        idx = np.flatnonzero(g['sample'].to_numpy())
        sense = g['sense_ms'].to_numpy()[idx]
        dsense = np.diff(sense)
        dsense = np.where(dsense < 0, dsense + SENSE_WRAP_MS, dsense)
        for j, (a, b) in enumerate(zip(idx[:-1], idx[1:])):
            mv = moving[a:b]
            mt = float(dt[a:b][mv].sum())
            out.append((robot, t[b] - t[a], dsense[j], mt,
                        float(dd[a:b][mv].sum()) / mt if mt > 0 else np.nan))
    return pd.DataFrame(out, columns=['robot', 'gap_s', 'sense_ms', 'moving_s', 'speed_mps'])


def _frame_period(t: np.ndarray) -> float:
    """Mean time between the tracker's frames: the run's span over its frame count - 1."""
    u = np.unique(t)
    return float((u[-1] - u[0]) / (u.size - 1))


def _cycle_s(gap: np.ndarray, frame_s: float) -> float:
    """The regular sampling cycle: the mean of the gaps within two frames of the median (the
    tracker's frame grid splits one cycle between two neighbouring frame counts; their mean
    is the cycle), leaving out the tail of longer gaps."""
    med = float(np.median(gap))
    return float(np.mean(gap[np.abs(gap - med) <= 2.0 * frame_s]))


def _ci(values: np.ndarray) -> list[float]:
    return [float(np.quantile(values, 0.025)), float(np.quantile(values, 0.975))]


def _uniform_bounds(factors: np.ndarray) -> tuple[float, float]:
    """Uniform [lo, hi] with the factors' mean and sd (sd 0 for a single factor)."""
    m = float(np.mean(factors))
    s = float(np.std(factors, ddof=1)) if factors.size > 1 else 0.0
    return m - np.sqrt(3.0) * s, m + np.sqrt(3.0) * s


def fit_physical(paths: Sequence[str | Path], speed_mps: float = 0.05, boot: int = 500,
                 seed: int = 0) -> dict[str, Any]:
    """The fitted values (see module doc) with 95 % bootstrap intervals, and the sim parameter
    overrides they give (``robot``: walk parameters, ``world``: body parameters)."""
    if boot < 10:
        raise ValueError(f'boot={boot} is out of range: must be >= 10')
    rng = np.random.default_rng(seed)
    frames = [read_frames(p) for p in paths]
    cyc = pd.concat([cycles(f).assign(run=i) for i, f in enumerate(frames)], ignore_index=True)
    frame_s = float(np.mean([_frame_period(f['t'].to_numpy()) for f in frames]))
    gap, sense = cyc['gap_s'].to_numpy(), cyc['sense_ms'].to_numpy()
    speed = cyc[['run', 'robot', 'speed_mps']].dropna()
    per_robot = speed.groupby(['run', 'robot'])['speed_mps'].median()
    factors = per_robot.to_numpy() / speed_mps
    robot_ids = sorted(speed['robot'].unique())
    rel = speed['speed_mps'].to_numpy() / per_robot.loc[
        list(zip(speed['run'], speed['robot']))].to_numpy()

    n = gap.size
    b_pause, b_tau, b_lo, b_hi, b_cv = [], [], [], [], []
    for _ in range(boot):
        i = rng.integers(0, n, n)
        p = float(np.median(sense[i]))
        b_pause.append(p)
        b_tau.append(1000.0 * _cycle_s(gap[i], frame_s) - p)
        pick = rng.choice(robot_ids, len(robot_ids))       # robots, then their runs
        f = np.concatenate([factors[per_robot.index.get_level_values('robot') == r]
                            for r in pick])
        lo, hi = _uniform_bounds(f)
        b_lo.append(lo)
        b_hi.append(hi)
        j = rng.integers(0, rel.size, rel.size)
        b_cv.append(float(np.std(rel[j])))
    pause = float(np.median(sense))
    tau = 1000.0 * _cycle_s(gap, frame_s) - pause
    lo, hi = _uniform_bounds(factors)
    a = AUTHORS_SPEED
    draws = np.clip(a['loc'] + np.random.default_rng(seed).gamma(a['shape'], a['scale'],
                                                                  100000), a['lo'], a['hi'])
    fitted = {
        'pause_ms': {'value': pause, 'ci95': _ci(np.array(b_pause)),
                     'what': 'median Sense Time increment per sample (sensing standstill)'},
        'tau_ms': {'value': tau, 'ci95': _ci(np.array(b_tau)),
                   'what': 'mean regular cycle (gaps within 2 frames of the median) minus '
                           'pause_ms'},
        'r_v_min': {'value': lo, 'ci95': _ci(np.array(b_lo)),
                    'what': 'uniform per-robot speed factor, lower bound (moments)'},
        'r_v_max': {'value': hi, 'ci95': _ci(np.array(b_hi)),
                    'what': 'uniform per-robot speed factor, upper bound (moments)'},
        'per_sample_cv': {'value': float(np.std(rel)), 'ci95': _ci(np.array(b_cv)),
                          'what': 'sd of per-cycle speed / the robot median (not simulated)'},
        'frame_s': {'value': frame_s, 'ci95': [frame_s, frame_s],
                    'what': 'tracker frame period (run span / frames)'},
    }
    return {
        'fitted': fitted,
        'data': {'runs': [str(p) for p in paths], 'cycles': int(n),
                 'gap_s_quantiles': dict(zip(('5', '25', '50', '75', '95'), np.quantile(
                     gap, [0.05, 0.25, 0.5, 0.75, 0.95]).round(3).tolist())),
                 'moving_s_median': float(np.median(cyc['moving_s'])),
                 'robot_speed_factors': {f'run{r}-robot{k}': round(float(v) / speed_mps, 4)
                                         for (r, k), v in per_robot.items()},
                 'speed_mps_nominal': speed_mps},
        'authors_speed_factor': {**a, 'mean': float(draws.mean()), 'sd': float(draws.std())},
        'ours_speed_factor': {'mean': float(np.mean(factors)),
                              'sd_between_robots': (hi - lo) / (2.0 * np.sqrt(3.0))},
        'robot': {'tau_ms': round(tau, 1), 'pause_ms': round(pause, 1), 'pause_in_tau': False,
                  'ca_in_tau': True},
        'world': {'body': {'r_v_min': round(lo, 4), 'r_v_max': round(hi, 4)}},
        'tracker': {'frame_s': round(frame_s, 4)},
        'bootstrap': {'resamples': boot, 'seed': seed},
    }


def calibrate_tau(result: dict, world_file: str, seed: int = 0, t_end_s: float = 1200.0,
                  rounds: int = 2) -> dict:
    """Correct ``tau_ms`` of a ``fit_physical`` result for the simulator's own timing: run the
    calibration set-up (one trial, the fitted model, sample times unquantised), measure its
    regular cycle as on the real data, and shift tau by the difference (``rounds`` times; the
    step grid of dt adds part of a step to each tau and each pause). Returns the result with
    ``robot.tau_ms`` replaced and the rounds under ``tau_by_simulation``."""
    import copy

    from swarm_analysis.core.similarity import consecutive_gaps, simulate_samples

    res = copy.deepcopy(result)
    frame_s = res['fitted']['frame_s']['value']
    target = (res['fitted']['tau_ms']['value'] + res['fitted']['pause_ms']['value']) / 1000.0
    tau = res['robot']['tau_ms']
    log = []
    for _ in range(rounds):
        model = {k: v for k, v in res.items() if k in ('robot', 'world')}
        model['robot'] = dict(model['robot'], tau_ms=tau)
        rec = simulate_samples(None, seed, 1, t_end_s, world_file, 'ideal', physical=model)
        dt, _ = consecutive_gaps(rec)
        cyc = _cycle_s(dt, frame_s)
        log.append({'tau_ms': tau, 'sim_cycle_s': cyc})
        tau = round(tau - 1000.0 * (cyc - target), 1)
    res['robot']['tau_ms'] = tau
    res['tau_by_simulation'] = {'real_cycle_s': target, 'rounds': log, 'tau_ms': tau}
    return res


def on_frame_grid(t: np.ndarray, frame_s: float, phase: float) -> np.ndarray:
    """Times moved to the next tracker frame ``phase + k frame_s`` at or after them."""
    if not (frame_s > 0):
        raise ValueError(f'frame_s={frame_s} is out of range: must be > 0')
    return phase + np.ceil((np.asarray(t, dtype=float) - phase) / frame_s - 1e-9) * frame_s
