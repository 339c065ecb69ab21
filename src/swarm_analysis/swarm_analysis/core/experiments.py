"""Randomized experiments on the batch engine: settings, sweeps, tidy records, summaries.

A ``Setting`` is one experimental condition (strategy, eta, fill ratio, swarm size, message
loss, sensor model, preset, optional parameter file and overrides, optional pattern difficulty).
``run_settings(settings, seed, trials)`` runs the same trial indices of ``seed`` under every
setting in one go (``executors.evaluate_many``): trial j has the same pattern (for a given
fill), start poses, motor offsets and random streams under every strategy, which is the
paper's "for a fair comparison, we fix the random seeds used to generate floor patterns".

Parameters (the paper's P* unless told otherwise): the robots' parameters start from
``preset(setting.preset)``: P* of PAPER.md for ``paper`` (gamma0, gamma, tau, theta_c, theta_o
= 7565 ms, 15000 ms, 2025 ms, 50 mm, 85); the journal parameters PAPER.md lists for
``rugbotsim`` (7860, 10725, 3778, 55, 381). ``params_file`` (a flat YAML as written by
``save_config``, e.g. the ``best_params.yaml`` of ``swarm-analysis pso``) and ``overrides``
replace them, then ``strategy`` and ``eta`` (if given) are set.

World per preset (``world_config``): ``paper`` = the batch engine's defaults (ToF at 0/+-25 deg,
motor asymmetry r_a ~ U(-0.125, 0.125)) with the noise-free ``ideal`` sensor (the paper's
Webots set-up); ``rugbotsim`` = the authors' code: side ToF at +-27 deg, r_a ~ U(-0.1, 0.1), the
``gamma`` sensor model. (The side sensors' 0.15 m range is immaterial: the walk reads ToF only
through range < theta_c <= 150 mm.) dt is 50 ms for both (docs/batch-engine.md, dt convergence);
pass ``dt=0.02`` for the authors' 20 ms control step.

Pattern difficulty (``pattern_with_morans_i``): the trial's own random pattern is moved, by
swapping a vibrating and a still tile at a time, until its Moran's I (rook weights, the
engine's ``arena.morans_i``) is within ``tol`` of the target; the swaps come from the trial's
own generator (``child_seed(seed, trial, DIFFICULTY)``), so every strategy and every rerun sees
the same pattern.

Records (STYLE.md 15): one tidy row per trial (``trial_rows``: setting, parameters, seed,
trial, metrics, code version), one per robot (``robot_rows``), one per sample if logged
(``sample_rows``), written by ``write_results`` to Parquet or CSV with a JSON summary.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
import functools
import json
import math
import os
from pathlib import Path
import subprocess
from typing import Any, Sequence

import numpy as np
import pandas as pd

from swarm_analysis.core import stats
from swarm_analysis.core.executors import EvalRequest, evaluate_many
from swarm_robot.core.params import (
    config_from_dict,
    config_to_dict,
    load_config,
    preset,
    PRESETS,
    RobotConfig,
    STRATEGIES,
)
from swarm_robot.core.rng import child_seed, PATTERN
from swarm_sim.core.arena import ArenaParams, random_pattern, tile_index
from swarm_sim.core.kinematics import BodyParams
from swarm_sim.core.radio import RadioParams
from swarm_sim.core.sensors import SENSOR_MODELS
from swarm_sim.core.tof import ToFParams
from swarm_sim.core.world import WorldConfig

# child_seed kind of the difficulty swaps (the world uses 0..7)
DIFFICULTY = 100
# the walk and decision parameters the PSO tunes (PAPER.md), in the paper's order
PSO_PARAMS = ('gamma0_ms', 'gamma_ms', 'tau_ms', 'theta_c_mm', 'theta_o')
ETA_GRID = (100.0, 500.0, 1000.0, 1500.0, 5000.0)
FILL_GRID = (0.44, 0.48, 0.52, 0.56)
LOSS_GRID = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5)
ROBOTS_GRID = (5, 10, 20, 50, 100)
DIFFICULTY_GRID = (-0.6, -0.3, 0.0, 0.3, 0.6)
FAULTY_GRID = (0, 1, 2)
TRACK_GRID = (0.0, 50.0, 100.0, 200.0, 400.0)
DEFAULT_SENSOR = {'paper': 'ideal', 'rugbotsim': 'gamma'}


@functools.lru_cache(maxsize=1)
def code_version() -> str:
    """``swarm_analysis <version>`` plus the git commit (and ``+dirty``) when in a checkout."""
    try:
        from importlib.metadata import version
        ver = version('swarm_analysis')
    except Exception:  # noqa: BLE001 - not installed as a distribution
        ver = '0.1.0'
    here = Path(__file__).resolve().parent
    try:
        sha = subprocess.run(['git', 'rev-parse', '--short=12', 'HEAD'], cwd=here,
                             capture_output=True, text=True, timeout=10, check=True).stdout
        dirty = subprocess.run(['git', 'status', '--porcelain', '--untracked-files=no'],
                               cwd=here, capture_output=True, text=True, timeout=10,
                               check=True).stdout
    except (OSError, subprocess.SubprocessError):
        return f'swarm_analysis {ver}'
    return f'swarm_analysis {ver} git {sha.strip()}{"+dirty" if dirty.strip() else ""}'


@dataclass(frozen=True)
class Setting:
    """One experimental condition (see module doc for where the parameters come from)."""

    strategy: str = 'soft'
    eta: float | None = None
    fill: float = 0.48
    robots: int = 5
    loss: float = 0.0
    sensor: str | None = None
    dt: float = 0.05
    t_end: float = 1200.0
    preset: str = 'paper'
    params_file: str | None = None
    overrides: tuple = ()
    morans_i: float | None = None
    burst_s: float = 0.0
    range_m: float = math.inf
    density: bool = False
    faulty: int = 0
    fault: str = 'stuck0'
    screen_z: float = 0.0
    track_tau_s: float = 0.0
    fill_after: float | None = None
    t_change_s: float = 600.0
    label: str = ''
    sweep: str = ''
    value: float = math.nan

    def __post_init__(self):
        if self.strategy not in STRATEGIES:
            raise ValueError(f'strategy={self.strategy!r} is not allowed: must be one of '
                             f'{", ".join(STRATEGIES)}')
        if self.preset not in PRESETS:
            raise ValueError(f'preset={self.preset!r} is not allowed: must be one of '
                             f'{", ".join(PRESETS)}')
        if self.sensor is not None and self.sensor not in SENSOR_MODELS:
            raise ValueError(f'sensor={self.sensor!r} is not allowed: must be one of '
                             f'{", ".join(sorted(SENSOR_MODELS))}')
        if not (0.0 <= self.loss <= 1.0):
            raise ValueError(f'loss={self.loss} is out of range: must be in [0, 1]')
        if not self.burst_s >= 0.0:
            raise ValueError(f'burst_s={self.burst_s} is out of range: must be >= 0')
        if self.morans_i is not None and not (-1.0 <= self.morans_i <= 1.0):
            raise ValueError(f'morans_i={self.morans_i} is out of range: must be in [-1, 1]')
        object.__setattr__(self, 'overrides', tuple(tuple(kv) for kv in dict(
            self.overrides).items()))
        if not self.label:
            object.__setattr__(self, 'label', self.strategy)
        # build once so that a bad value fails here, naming the parameter
        self.robot_config()
        self.world_config()
        self.radio_params()

    @property
    def sensor_name(self) -> str:
        """The sensor model (the preset's default when not given)."""
        return self.sensor or DEFAULT_SENSOR[self.preset]

    def robot_config(self) -> RobotConfig:
        """The robots' parameters of this setting."""
        return _robot_config(self.preset, self.params_file, self.overrides, self.strategy,
                             self.eta, self.screen_z, self.track_tau_s)

    def world_config(self) -> WorldConfig:
        """The simulated world of this setting."""
        w = world_config(self.preset, self.robots, self.fill, self.sensor_name, self.dt)
        change = dict(faulty=self.faulty, fault=self.fault, fill_after=self.fill_after,
                      t_change_s=self.t_change_s)
        if self.density:
            # the paper's density (5 robots on 1 m x 1 m): the side grows as sqrt(robots / 5)
            side = w.arena.size_m * math.sqrt(self.robots / 5.0)
            change['arena'] = ArenaParams(size_m=side, tiles_per_side=w.arena.tiles_per_side)
        return replace(w, **change)

    def radio_params(self) -> RadioParams:
        """The broadcast's loss model: mean loss ``loss``, i.i.d. (``burst_s`` = 0) or in
        Gilbert-Elliott bursts of mean ``burst_s`` s (every copy lost in the bad state, none
        in the good one, mean good time ``burst_s (1 - loss) / loss``, so the long-run loss
        is ``loss``); a receiver beyond ``range_m`` never hears."""
        if self.burst_s > 0.0 and 0.0 < self.loss < 1.0:
            return RadioParams(drop_prob=0.0, ge_mean_bad_s=self.burst_s, ge_loss_bad=1.0,
                               ge_mean_good_s=self.burst_s * (1.0 - self.loss) / self.loss,
                               range_m=self.range_m)
        return RadioParams(drop_prob=self.loss, range_m=self.range_m)

    def to_dict(self) -> dict:
        """JSON-able description, with the resolved sensor and the effective eta."""
        d = asdict(self)
        d['overrides'] = dict(self.overrides)
        d['sensor'] = self.sensor_name
        d['eta'] = self.robot_config().strategy.eta
        return d


@functools.lru_cache(maxsize=256)
def _robot_config(preset_name, params_file, overrides, strategy, eta, screen_z=0.0,
                  track_tau_s=0.0) -> RobotConfig:
    cfg = preset(preset_name)
    if params_file:
        cfg = load_config(params_file, cfg)
    if overrides:
        cfg = config_from_dict(dict(overrides), cfg)
    change = {'strategy': strategy}
    if eta is not None:
        change['eta'] = float(eta)
    cfg = replace(cfg, strategy=replace(cfg.strategy, **change))
    if screen_z:
        cfg = replace(cfg, receive=replace(cfg.receive, screen_z=float(screen_z)))
    if track_tau_s:
        cfg = replace(cfg, decision=replace(cfg.decision, track_tau_s=float(track_tau_s)))
    return cfg


def world_config(preset_name: str = 'paper', robots: int = 5, fill: float = 0.48,
                 sensor: str | None = None, dt: float = 0.05) -> WorldConfig:
    """The world of a preset (module doc): paper = engine defaults, rugbotsim = authors' code."""
    sensor = sensor or DEFAULT_SENSOR[preset_name]
    if preset_name == 'rugbotsim':
        return WorldConfig(n_robots=robots, fill=fill, sensor=sensor, dt=dt,
                           tof=ToFParams(angles_deg=(0.0, 27.0, -27.0)),
                           body=BodyParams(r_a_max=0.1))
    return WorldConfig(n_robots=robots, fill=fill, sensor=sensor, dt=dt)


# pattern difficulty --------------------------------------------------------------------------


def _morans_i_many(grids: np.ndarray) -> np.ndarray:
    """Moran's I (rook binary weights) of each grid in ``grids`` (m, k, k)."""
    g = grids.astype(float)
    z = g - g.mean(axis=(1, 2), keepdims=True)
    den = np.sum(z * z, axis=(1, 2))
    num = 2.0 * (np.sum(z[:, :, 1:] * z[:, :, :-1], axis=(1, 2))
                 + np.sum(z[:, 1:, :] * z[:, :-1, :], axis=(1, 2)))
    k = g.shape[1]
    w = 2.0 * (k * (k - 1) + (k - 1) * k)
    with np.errstate(divide='ignore', invalid='ignore'):
        return np.where(den > 0, g[0].size / w * num / den, np.nan)


def pattern_with_morans_i(start: np.ndarray, target: float, rng: np.random.Generator,
                          tol: float = 0.05, max_steps: int = 2000) -> np.ndarray:
    """``start`` changed by tile swaps until |Moran's I - target| <= tol (module doc).

    Each step evaluates every swap of a vibrating and a still tile and takes one of those that
    bring I closer to ``target`` uniformly at random (any swap when none does). Raises
    ValueError if the target is not reached in ``max_steps`` steps.
    """
    grid = np.asarray(start, dtype=bool).copy()
    k = grid.shape[0]
    n_vib = int(grid.sum())
    if n_vib in (0, grid.size):
        raise ValueError(f'morans_i={target} is not allowed for a pattern with {n_vib} of '
                         f"{grid.size} tiles vibrating (Moran's I is undefined)")
    best = math.inf
    for _ in range(max_steps):
        cur = float(_morans_i_many(grid[None])[0])
        err = abs(cur - target)
        best = min(best, err)
        if err <= tol:
            return grid
        flat = grid.ravel()
        on, off = np.flatnonzero(flat), np.flatnonzero(~flat)
        a = np.repeat(on, off.size)
        b = np.tile(off, on.size)
        cands = np.repeat(flat[None], a.size, axis=0)
        cands[np.arange(a.size), a] = False
        cands[np.arange(a.size), b] = True
        errs = np.abs(_morans_i_many(cands.reshape(-1, k, k)) - target)
        better = np.flatnonzero(errs < err)
        pick = better if better.size else np.arange(a.size)
        grid = cands[pick[rng.integers(pick.size)]].reshape(k, k)
    raise ValueError(f'morans_i={target} was not reached within {tol} for {n_vib} of '
                     f'{grid.size} vibrating tiles (closest: {best:.3f} away); for 12 of 25 '
                     "tiles Moran's I lies in [-1, 0.65]")


def difficulty_patterns(seed: int, trials: Sequence[int], fill: float, target: float,
                        arena: ArenaParams | None = None, tol: float = 0.05) -> list:
    """One pattern per trial: the trial's own random pattern moved to Moran's I ~ target."""
    arena = ArenaParams() if arena is None else arena
    out = []
    for j in trials:
        start = random_pattern(fill, np.random.default_rng(child_seed(seed, int(j), PATTERN)),
                               arena)
        rng = np.random.default_rng(child_seed(seed, int(j), DIFFICULTY))
        out.append(pattern_with_morans_i(start, target, rng, tol))
    return out


# running -------------------------------------------------------------------------------------


def setting_request(setting: Setting, seed: int, trials: Sequence[int],
                    log_samples: bool = False) -> EvalRequest:
    """The batch-engine request of one setting."""
    world = setting.world_config()
    patterns = None
    if setting.morans_i is not None:
        patterns = tuple(difficulty_patterns(seed, trials, setting.fill, setting.morans_i,
                                             world.arena))
    return EvalRequest(setting.robot_config(), int(seed), tuple(int(t) for t in trials),
                       world, setting.radio_params(), setting.t_end, patterns, log_samples)


def run_settings(settings: Sequence[Setting], seed: int, trials: Sequence[int],
                 executor=None, progress=None, log_samples: bool = False) -> list:
    """Raw engine records per setting (same trials of ``seed`` for each), in one submission.

    ``log_samples`` is one flag for all settings or one per setting.
    """
    logs = (list(log_samples) if isinstance(log_samples, (list, tuple))
            else [bool(log_samples)] * len(settings))
    reqs = [setting_request(s, seed, trials, lg) for s, lg in zip(settings, logs)]
    return evaluate_many(reqs, executor, progress)


_SKIP = ('decision_changes', 'samples')


def trial_rows(records: Sequence[dict], setting: Setting, extra: dict | None = None) -> list:
    """Tidy rows, one per trial: setting, parameters, then the record's scalars."""
    cfg = setting.robot_config()
    flat = config_to_dict(cfg)
    head = {'label': setting.label, 'sweep': setting.sweep, 'value': float(setting.value),
            'preset': setting.preset, 'strategy': setting.strategy, 'eta': cfg.strategy.eta,
            'k': cfg.strategy.k, 'fill_nominal': setting.fill, 'robots': setting.robots,
            'loss': setting.loss, 'sensor': setting.sensor_name,
            'target_morans_i': math.nan if setting.morans_i is None else setting.morans_i,
            'burst_s': setting.burst_s, 'range_m': setting.range_m,
            'arena_m': setting.world_config().arena.size_m, 'fault': setting.fault,
            'screen_z': setting.screen_z, 'track_tau_s': setting.track_tau_s,
            'fill_after': math.nan if setting.fill_after is None else setting.fill_after,
            't_change_s': setting.t_change_s}
    head.update({p: flat[p] for p in PSO_PARAMS})
    if extra:
        head.update(extra)
    rows = []
    version = code_version()
    for rec in records:
        row = dict(head)
        for key, v in rec.items():
            if key in _SKIP or key.startswith('robot_') or key == 'strategy':
                continue
            row[key] = v
        row['code_version'] = version
        rows.append(row)
    return rows


def robot_rows(records: Sequence[dict], setting: Setting, extra: dict | None = None) -> list:
    """Tidy rows, one per robot per trial (the records' ``robot_*`` lists unrolled)."""
    out = []
    for rec in records:
        for i in range(rec['n_robots']):
            row = {'label': setting.label, 'sweep': setting.sweep, 'value': float(setting.value),
                   'strategy': setting.strategy, 'seed': rec['seed'], 'trial': rec['trial'],
                   'robot': i}
            if extra:
                row.update(extra)
            for key, v in rec.items():
                if key.startswith('robot_'):
                    row[key[len('robot_'):]] = v[i]
            out.append(row)
    return out


def sample_rows(records: Sequence[dict], setting: Setting) -> list:
    """Tidy rows, one per logged sample (records run with ``log_samples``), with its tile."""
    arena = setting.world_config().arena
    out = []
    for rec in records:
        s = rec.get('samples')
        if not s:
            continue
        col, row = tile_index(np.asarray(s['x']), np.asarray(s['y']), arena)
        for i in range(len(s['time'])):
            out.append({'label': setting.label, 'strategy': setting.strategy,
                        'seed': rec['seed'], 'trial': rec['trial'], 'robot': s['robot'][i],
                        'time': s['time'][i], 'x': s['x'][i], 'y': s['y'][i],
                        'obs': s['obs'][i], 'col': int(col[i]), 'row': int(row[i])})
    return out


# summaries -----------------------------------------------------------------------------------


def summarize(rows: Sequence[dict], rng: np.random.Generator | None = None) -> dict:
    """The headline numbers of one setting's trials.

    decision_time {mean, median, std, p90, n} (s; T_end for trials not fully decided),
    accuracy {mean, median, std}, ``undecided_fraction`` = share of trials in which some robot
    had not decided at T_end, ``correct_fraction`` = share of robots whose final decision is
    the right one (undecided robots count as not correct), ``robot_undecided_fraction``,
    mean ``cost`` (c_j); with ``rng``, 95 % bootstrap intervals of the two means.
    """
    dt = np.array([r['decision_time'] for r in rows], dtype=float)
    acc = np.array([r['accuracy'] for r in rows], dtype=float)
    n_rob = np.array([r['n_robots'] - r.get('n_faulty', 0) for r in rows], dtype=float)
    out = {'decision_time': stats.describe(dt)}
    a = stats.describe(acc)
    out['accuracy'] = {k: a[k] for k in ('mean', 'median', 'std')}
    tot = float(n_rob.sum())
    out['undecided_fraction'] = (float(np.mean([not r['all_decided'] for r in rows]))
                                 if rows else math.nan)
    out['correct_fraction'] = (float(sum(r['n_correct'] for r in rows)) / tot) if tot else \
        math.nan
    out['robot_undecided_fraction'] = (1.0 - float(sum(r['n_decided'] for r in rows)) / tot
                                       if tot else math.nan)
    out['cost'] = float(np.mean([r['cost'] for r in rows])) if rows else math.nan
    out['trials'] = len(rows)
    if rng is not None:
        out['decision_time']['mean_ci95'] = list(stats.bootstrap_ci(dt, rng))
        out['accuracy']['mean_ci95'] = list(stats.bootstrap_ci(acc, rng))
    return out


def _paired(a_rows, b_rows) -> None:
    ka = [(r['seed'], r['trial']) for r in a_rows]
    kb = [(r['seed'], r['trial']) for r in b_rows]
    if ka != kb:
        raise ValueError('the two settings did not run the same (seed, trial) list')


def change(a_rows: Sequence[dict], b_rows: Sequence[dict], rng: np.random.Generator) -> dict:
    """Change of mean decision time and mean accuracy from setting a to b (paired bootstrap)."""
    _paired(a_rows, b_rows)
    out = {}
    for key in ('decision_time', 'accuracy'):
        out[key] = stats.pct_change_ci([r[key] for r in a_rows], [r[key] for r in b_rows], rng)
    return out


def compare_summary(rows_by_strategy: dict, seed: int) -> dict:
    """Per strategy: its summary and ``change_vs`` every other strategy (b = this one)."""
    out = {}
    names = list(rows_by_strategy)
    for i, s in enumerate(names):
        doc = summarize(rows_by_strategy[s], stats.stat_rng(seed, 1, i))
        doc['change_vs'] = {o: change(rows_by_strategy[o], rows_by_strategy[s],
                                      stats.stat_rng(seed, 2, i, j))
                            for j, o in enumerate(names) if o != s}
        out[s] = doc
    return out


def compare_doc(settings, res, seed: int) -> dict:
    """The compare summary of an ``ExperimentResult`` of one setting per strategy."""
    by = {s.strategy: rows for s, rows in zip(settings, res.trials)}
    return compare_summary(by, seed)


def _key(value: float):
    return None if value is None or (isinstance(value, float) and math.isnan(value)) \
        else float(value)


def sweep_doc(settings, res, seed: int) -> dict:
    """``results`` keyed by label: summary, strategy, value, change_vs the references."""
    rows_of = {s.label: rows for s, rows in zip(settings, res.trials)}
    by = {(s.strategy, _key(s.value)): s.label for s in settings}
    out = {}
    for i, s in enumerate(settings):
        doc = {'strategy': s.strategy, 'value': s.value}
        doc.update(summarize(rows_of[s.label], stats.stat_rng(seed, 3, i)))
        refs = ('none', 'positive') if s.strategy == 'soft' else \
            (('none',) if s.strategy == 'positive' else ())
        ch = {}
        for j, ref in enumerate(refs):
            lab = by.get((ref, _key(s.value))) or by.get((ref, None))
            if lab is not None and lab != s.label:
                ch[ref] = change(rows_of[lab], rows_of[s.label],
                                    stats.stat_rng(seed, 4, i, j))
        if ch:
            doc['change_vs'] = ch
        out[s.label] = doc
    return out


# sweeps --------------------------------------------------------------------------------------

SWEEPS = {
    'eta': {'field': 'eta', 'values': ETA_GRID, 'cast': float,
            'help': 'soft-feedback eta (u^s only; u- and u+ run once as references)'},
    'fill': {'field': 'fill', 'values': FILL_GRID, 'cast': float, 'help': 'fill ratio f'},
    'loss': {'field': 'loss', 'values': LOSS_GRID, 'cast': float,
             'help': 'message drop probability (0-0.5 = 0-50 %)'},
    'robots': {'field': 'robots', 'values': ROBOTS_GRID, 'cast': int,
               'help': 'swarm size (5-100 robots)'},
    'difficulty': {'field': 'morans_i', 'values': DIFFICULTY_GRID, 'cast': float,
                   'help': "target Moran's I of the pattern (-1: checkerboard, 0.65: halves)"},
    'faulty': {'field': 'faulty', 'values': FAULTY_GRID, 'cast': int,
               'help': 'faulty robots k of N (the fault: --fault; the defence: --screen-z)'},
    'track': {'field': 'track_tau_s', 'values': TRACK_GRID, 'cast': float,
              'help': 'tracking time constant of the evidence, s (0 = the paper; the '
                      'surface change: --fill-after, --t-change)'},
}


def sweep_settings(param: str, values: Sequence, base: Setting,
                   strategies: Sequence[str] = STRATEGIES, baselines: bool = True) -> list:
    """Settings of a sweep over ``param`` (a key of ``SWEEPS``).

    For ``eta`` only the soft strategy varies; with ``baselines`` u- and u+ run once (value
    NaN) as the references the paper's eta figure shows. Every other parameter runs each of
    ``strategies`` at each value.
    """
    if param not in SWEEPS:
        raise ValueError(f'sweep parameter {param!r} is not allowed: must be one of '
                         f'{", ".join(SWEEPS)}')
    spec = SWEEPS[param]
    for v in values:
        if spec['cast'] is int and not float(v).is_integer():
            raise ValueError(f'{param} value {v} is not allowed: must be an integer')
    vals = [spec['cast'](v) for v in values]
    if not vals:
        raise ValueError('--values: give at least one value')
    out = []
    if param == 'eta':
        if baselines:
            for s in ('none', 'positive'):
                out.append(replace(base, strategy=s, label=s, sweep=param, value=math.nan))
        for v in vals:
            out.append(replace(base, strategy='soft', eta=v, label=f'soft@eta={v:g}',
                               sweep=param, value=v))
        return out
    for v in vals:
        for s in strategies:
            out.append(replace(base, strategy=s, label=f'{s}@{param}={v:g}', sweep=param,
                               value=float(v), **{spec['field']: v}))
    return out


# writing -------------------------------------------------------------------------------------

FORMATS = ('parquet', 'csv')


def write_table(rows, path_stem: str | Path, fmt: str = 'parquet') -> Path:
    """Write tidy rows (dicts or a DataFrame) to ``path_stem.parquet`` or ``.csv``."""
    if fmt not in FORMATS:
        raise ValueError(f'format={fmt!r} is not allowed: must be one of {", ".join(FORMATS)}')
    path = Path(f'{path_stem}.{fmt}')
    df = rows if isinstance(rows, pd.DataFrame) else pd.DataFrame(list(rows))
    if fmt == 'parquet':
        df.to_parquet(path, index=False)
    else:
        df.to_csv(path, index=False)
    return path


def read_table(path: str | Path) -> pd.DataFrame:
    """Read a table written by ``write_table``."""
    path = Path(path)
    return pd.read_parquet(path) if path.suffix == '.parquet' else pd.read_csv(path)


def find_table(folder: str | Path, name: str) -> Path | None:
    """``folder/name.parquet`` or ``folder/name.csv``, whichever exists (None if neither)."""
    for fmt in FORMATS:
        p = Path(folder) / f'{name}.{fmt}'
        if p.exists():
            return p
    return None


def json_text(doc: Any) -> str:
    """Strict JSON (NaN/inf as null, numpy scalars as Python), indent 1."""
    from swarm_analysis.core.realdata import json_safe
    return json.dumps(json_safe(doc), indent=1, allow_nan=False)


def write_summary(doc: dict, out_dir: str | Path) -> Path:
    """Write ``summary.json`` into ``out_dir`` (atomically)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / 'summary.json'
    tmp = path.with_suffix('.json.tmp')
    tmp.write_text(json_text(doc) + '\n')
    os.replace(tmp, path)
    return path


def write_results(out_dir: str | Path, tables: dict, doc: dict, fmt: str = 'parquet') -> dict:
    """Write every non-empty table and the summary; returns {name: path}."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = {}
    for name, rows in tables.items():
        if len(rows):
            files[name] = write_table(rows, out / name, fmt).name
    doc = dict(doc)
    doc['files'] = files
    write_summary(doc, out)
    return files


@dataclass
class ExperimentResult:
    """Rows of a set of settings (one list per setting, same order)."""

    settings: list
    trials: list = field(default_factory=list)
    robots: list = field(default_factory=list)
    samples: list = field(default_factory=list)

    def rows_of(self, i: int) -> list:
        """The trial rows of setting i."""
        return self.trials[i]


def run_experiment(settings: Sequence[Setting], seed: int, trials: Sequence[int],
                   executor=None, progress=None, log_samples: bool = False,
                   extra: dict | None = None) -> ExperimentResult:
    """Run ``settings`` on the same trials and turn the records into tidy rows."""
    recs = run_settings(settings, seed, trials, executor, progress, log_samples)
    res = ExperimentResult(list(settings))
    for s, r in zip(settings, recs):
        res.trials.append(trial_rows(r, s, extra))
        res.robots.append(robot_rows(r, s, extra))
        res.samples.append(sample_rows(r, s) if log_samples else [])
    return res


def flat_params(setting: Setting) -> dict:
    """Every robot parameter of the setting (flat names), for the JSON summaries."""
    return config_to_dict(setting.robot_config())
