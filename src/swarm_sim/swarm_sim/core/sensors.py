"""Sensor models: what a robot observes when it samples the floor.

Three models, picked by name from ``SENSOR_MODELS`` (an explicit registry, STYLE.md 5):

``ideal``
    The paper's simulation: the observation is the type of the tile under the robot's centre,
    noise-free. No energy exists (``energy`` is NaN) and no random number is drawn. Compiled
    (``kernels.ideal_obs``; the batch engine's trial loop calls it too).
``gamma``
    The authors' released simulator (PAPER.md, "Where the authors' released code differs"): the
    energy E is drawn from a gamma distribution fitted per tile type (tile under the centre) and
    thresholded at ``theta_e = 1.33``. One uniform per row per call. Compiled
    (``kernels.gamma_energy``, with scipy's own gammaincinv; called by the trial loop too).
``accelerometer``
    A synthesised 350 Hz accelerometer stream over the 500 ms window, fed through the robot's
    own high-pass + RMS + theta_E (``swarm_robot.core.vibration``). Gravity on z, the tile's
    vibration (a sinusoid at ``motor_hz`` with a log-normal amplitude per window), a background
    vibration present everywhere (the frame carries the motors' shaking to every tile), and
    white sensor noise. The robot touches the floor at four contact points (the corners of its
    footprint, turned by its heading, shifted by a Gaussian position error); the tile vibration
    it feels is the mean over the contacts of the tiles' amplitudes, so near an edge between a
    vibrating and a still tile the energy is intermediate and the observation ambiguous, as on
    the real arena. Constants fitted to the real runs live in ``accel_model.yaml`` (written by
    ``benchmarks/fit_accel_model.py``; see docs/sensor-model.md).

Every model has ``observe(xy, heading, patterns, trial_of_row, streams, rows) -> (obs, energy)``
(docs/dev/core-api.md), vectorised over the ``k`` rows given:

- ``xy`` (k, 2) metres, ``heading`` (k,) rad, in arena coordinates (origin at a corner).
- ``patterns``: the vibrating tiles, indexed ``[row, col]`` with row = tiles - 1 - floor(y / tile)
  (the world.txt convention), one grid ``(n, n)`` or one per trial ``(T, n, n)``, or flat
  ``(n*n,)`` / ``(T, n*n)`` (flat index row * n + col). Bool, or float >= 0: a float is the
  tile's vibration amplitude relative to the nominal one (0 = still), so a caller may give
  tiles unequal strength; ``ideal`` and ``gamma`` treat any value > 0 as vibrating.
- ``trial_of_row``: the trial (index into ``patterns``) of each row given, shape ``(k,)``; an
  array over all rows of ``streams`` (shape ``(streams.n,)``, indexed with ``rows``) is accepted
  when ``streams.n != k``; None when ``patterns`` is one grid.
- ``streams``: ``swarm_robot.core.rng.Streams``; every random draw comes from the rows given.
- ``rows``: index array or bool mask over ``streams`` rows.
- Returns ``obs`` int8 (k,) and ``energy`` float64 (k,) (m/s^2 RMS, the unit of the real data).

The raw samples for the ROS sim node (which publishes them; the robot node filters them itself)
come from ``AccelStream`` (continuous chunks) or ``synth_window`` (one window at a pose).

Arena geometry comes from ``swarm_sim.core.arena`` (``ArenaParams``, ``tile_index``): tile 0.2 m,
5 x 5, row = 4 - floor(y / 0.2) by default; pass ``arena=ArenaParams(...)`` for another one.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np
from scipy.special import ndtri
import yaml

from swarm_robot.core.jit import arg
from swarm_robot.core.params import SensingParams
from swarm_robot.core.rng import Streams
from swarm_robot.core.vibration import magnitude, observation, rms_energy
from swarm_sim.core import kernels
from swarm_sim.core.arena import ArenaParams, tile_index

ACCEL_MODEL_YAML = Path(__file__).with_name('accel_model.yaml')
STANDARD_GRAVITY = 9.80665
_TINY = 2.0 ** -54


def _check_range(name: str, value: float, lo: float, hi: float) -> None:
    if not (lo <= value <= hi):  # also rejects NaN
        raise ValueError(f'{name}={value!r} is out of range: must be in [{lo}, {hi}]')


# ---------------------------------------------------------------------------------------------
# arena geometry


def _dims(arena: ArenaParams | None) -> tuple[float, int]:
    """(tile edge length in m, tiles per side) of ``arena`` (None = 1 m, 5 x 5)."""
    arena = ArenaParams() if arena is None else arena
    return float(arena.tile_m), int(arena.tiles_per_side)


def tile_of(x, y, arena: ArenaParams | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Tile ``(col, row)`` of points (``arena.tile_index``; row counted from the largest y)."""
    return tile_index(x, y, ArenaParams() if arena is None else arena)


def pattern_grid(patterns, n: int) -> np.ndarray:
    """Patterns as a float array ``(T, n, n)`` indexed ``[trial, row, col]`` (see module doc)."""
    p = np.asarray(patterns)
    if p.dtype == bool:
        p = p.astype(float)
    else:
        p = p.astype(float, copy=False)
    if p.shape == (n, n):
        p = p[None]
    elif p.shape == (n * n,):
        p = p.reshape(1, n, n)
    elif p.ndim == 2 and p.shape[1] == n * n:
        p = p.reshape(-1, n, n)
    elif not (p.ndim == 3 and p.shape[1:] == (n, n)):
        raise ValueError(f'patterns of shape {p.shape} do not fit a {n} x {n} arena: '
                         f'expected ({n}, {n}), (T, {n}, {n}), ({n * n},) or (T, {n * n})')
    if np.any(~np.isfinite(p)) or np.any(p < 0):
        raise ValueError('patterns must be finite and >= 0 (bool, or relative amplitude)')
    return p


def _row_index(rows, streams: Streams) -> np.ndarray:
    rows = np.asarray(rows)
    if rows.dtype == bool:
        if rows.shape != (streams.n,):
            raise ValueError(f'mask of shape {rows.shape} does not fit {streams.n} rows')
        return np.flatnonzero(rows)
    return rows.astype(np.int64, copy=False).reshape(-1)


def _trials(trial_of_row, rows: np.ndarray, n_streams: int, n_patterns: int) -> np.ndarray:
    k = rows.size
    if trial_of_row is None:
        if n_patterns != 1:
            raise ValueError(f'trial_of_row is None but patterns hold {n_patterns} trials')
        return np.zeros(k, dtype=np.int64)
    t = np.asarray(trial_of_row, dtype=np.int64).reshape(-1)
    if t.size != k:
        if t.size != n_streams:
            raise ValueError(f'trial_of_row has {t.size} entries: expected k={k} (one per row '
                             f'given) or streams.n={n_streams} (one per stream row)')
        t = t[rows]
    if k and (t.min() < 0 or t.max() >= n_patterns):
        raise ValueError(f'trial_of_row refers to trials outside [0, {n_patterns - 1}]')
    return t


def _check_pose(xy, heading, k: int) -> tuple[np.ndarray, np.ndarray]:
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    heading = np.asarray(heading, dtype=float).reshape(-1)
    if xy.shape[0] != k or heading.shape[0] != k:
        raise ValueError(f'xy {xy.shape} and heading {heading.shape} must have one entry per '
                         f'row given ({k})')
    return xy, heading


def _uniform_block(streams: Streams, rows: np.ndarray, m: int) -> np.ndarray:
    """``m`` consecutive uniforms of each row in ``rows``: array (k, m), column j = j-th draw."""
    out = np.empty((rows.size, m))
    for j in range(m):
        out[:, j] = streams.uniform(rows)
    return out


def _normal(u: np.ndarray) -> np.ndarray:
    """Standard normal by inverse transform of U[0, 1) (0 is nudged to stay finite)."""
    return ndtri(np.clip(u, _TINY, 1.0 - _TINY))


class SensorModel(Protocol):
    """What every sensor model provides (see module docstring)."""

    name: str

    def observe(self, xy, heading, patterns, trial_of_row, streams: Streams,
                rows, theta_e: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Observation (int8) and energy (float) of each row given, thresholded at the
        robot's ``theta_e`` (None: the model's default)."""

    def window(self, xy, heading, patterns, trial_of_row, streams: Streams,
               rows) -> 'Window':
        """What a robot's IMU gives for one sample window at each pose (the live sim sends
        it): the same draws, in the same order, as ``observe``."""

    def check_threshold(self, theta_e: float) -> None:
        """Raise ValueError if the model cannot honour the robot's threshold ``theta_e``."""


@dataclass
class Window:
    """One sample window per row: raw samples float32 (k, m) m/s^2, and ``energy`` (k,): the
    window's E where the model draws it directly (gamma), NaN where the robot's own detector
    computes it from the samples (``window_energy``)."""

    ax: np.ndarray
    ay: np.ndarray
    az: np.ndarray
    energy: np.ndarray


def window_energy(ax, ay, az, energy: float, sensing: SensingParams) -> float:
    """The robot's E of one window: ``energy`` when the model gave it, else high-pass + RMS
    of the samples' magnitude (float32 samples, as a robot's IMU gives them)."""
    if np.isfinite(energy):
        return float(energy)
    a = magnitude(np.asarray(ax, dtype=np.float32), np.asarray(ay, dtype=np.float32),
                  np.asarray(az, dtype=np.float32))
    return float(rms_energy(a[None, :], sensing)[0])


def uses_detector(name: str) -> bool:
    """True for models whose observation runs the robot's own detector (its sensing params)."""
    return name == 'accelerometer'


# ---------------------------------------------------------------------------------------------
# ideal


class IdealSensor:
    """The tile under the robot's centre, noise-free; energy is NaN; no draws."""

    name = 'ideal'

    def __init__(self, arena: ArenaParams | None = None):
        self.arena = arena

    def observe(self, xy, heading, patterns, trial_of_row, streams: Streams, rows,
                theta_e: float | None = None):
        """Observation = 1 if the tile under the centre vibrates; energy NaN."""
        if theta_e is not None:
            self.check_threshold(theta_e)
        obs, _ = self._tiles(xy, heading, patterns, trial_of_row, streams, rows)
        return obs, np.full(obs.size, np.nan)

    def _tiles(self, xy, heading, patterns, trial_of_row, streams, rows):
        rows = _row_index(rows, streams)
        xy, heading = _check_pose(xy, heading, rows.size)
        tile, n = _dims(self.arena)
        grid = pattern_grid(patterns, n)
        trial = _trials(trial_of_row, rows, streams.n, grid.shape[0])
        obs = np.empty(rows.size, dtype=np.int8)
        kernels.ideal_rows(arg(xy[:, 0]), arg(xy[:, 1]), arg(grid), arg(trial, np.int64),
                           tile, n, obs)
        return obs, rows

    def window(self, xy, heading, patterns, trial_of_row, streams: Streams, rows,
               sensing: SensingParams | None = None) -> Window:
        """Clean samples that the robot's detector reads as the tile under the centre: gravity
        on z plus, on a vibrating tile, a sinusoid far above any allowed threshold."""
        obs, _ = self._tiles(xy, heading, patterns, trial_of_row, streams, rows)
        ax, ay, az = _ideal_samples(obs, SensingParams() if sensing is None else sensing)
        return Window(ax, ay, az, np.full(obs.size, np.nan))

    def check_threshold(self, theta_e: float) -> None:
        """Clean samples give E = 0 on a still tile and ``ideal_energy()`` on a vibrating one:
        a threshold must lie in between."""
        top = ideal_energy()
        if not (0.0 <= theta_e < top):
            raise ValueError(f'theta_e={theta_e!r} is out of range for the ideal sensor: it '
                             f'must be in [0, {top:.4g}) (the energy of its clean vibration)')


IDEAL_HZ = 90.0          # frequency of the ideal vibration, Hz (below the 175 Hz Nyquist limit)
IDEAL_AMPLITUDE = 20.0   # its amplitude on z, m/s^2: high-passed RMS ~ 10 m/s^2


def ideal_az(vib: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The ideal sensor's z acceleration (m/s^2): gravity plus, where ``vib`` (rows, 1) is 1,
    the clean vibration, at sample times ``t`` (s); the window model's and the continuous
    stream's (``live.LiveSim``)."""
    return STANDARD_GRAVITY + vib * IDEAL_AMPLITUDE * np.sin(2 * np.pi * IDEAL_HZ * t)


def _ideal_samples(obs: np.ndarray, sensing: SensingParams):
    m = sensing.window_n
    t = np.arange(m) / sensing.rate_hz
    az = ideal_az(obs.astype(np.float64)[:, None], t)
    zero = np.zeros((obs.size, m), dtype=np.float32)
    return zero, zero.copy(), az.astype(np.float32)


def ideal_energy(sensing: SensingParams | None = None) -> float:
    """E of the ideal sensor's window on a vibrating tile, through the default detector."""
    sensing = SensingParams() if sensing is None else sensing
    ax, ay, az = _ideal_samples(np.ones(1, dtype=np.int8), sensing)
    return window_energy(ax[0], ay[0], az[0], np.nan, sensing)


# ---------------------------------------------------------------------------------------------
# gamma


@dataclass(frozen=True)
class GammaSensorParams:
    """The authors' fitted energy distributions (scipy's shape/loc/scale) and threshold."""

    theta_e: float = 1.33
    shape_still: float = 2.52194
    scale_still: float = 0.28754
    loc_still: float = 0.13731
    shape_vib: float = 5.33497
    scale_vib: float = 0.5132
    loc_vib: float = -0.2001

    def __post_init__(self):
        _check_range('theta_e', self.theta_e, 0.0, 1e3)
        for name in ('shape_still', 'scale_still', 'shape_vib', 'scale_vib'):
            _check_range(name, getattr(self, name), 1e-6, 1e3)
        for name in ('loc_still', 'loc_vib'):
            _check_range(name, getattr(self, name), -1e3, 1e3)


class GammaSensor:
    """E ~ Gamma(shape, loc, scale) of the tile type under the centre; O = E > theta_e.

    One uniform per row per call, turned into E by the inverse CDF. The authors' vibrating-tile
    fit has loc < 0, so E < 0 is possible (probability ~1e-4); kept as fitted.
    """

    name = 'gamma'

    def __init__(self, params: GammaSensorParams | None = None, arena: ArenaParams | None = None):
        self.params = GammaSensorParams() if params is None else params
        self.arena = arena

    def observe(self, xy, heading, patterns, trial_of_row, streams: Streams, rows,
                theta_e: float | None = None):
        """Energy drawn per tile type, thresholded at ``theta_e`` (None: ``params.theta_e``)."""
        energy = self._energy(xy, heading, patterns, trial_of_row, streams, rows)
        th = self.params.theta_e if theta_e is None else theta_e
        self.check_threshold(th)
        return observation(energy, th), energy

    def window(self, xy, heading, patterns, trial_of_row, streams: Streams, rows,
               sensing: SensingParams | None = None) -> Window:
        """The drawn energy itself (the authors' simulated sensing has no samples)."""
        energy = self._energy(xy, heading, patterns, trial_of_row, streams, rows)
        empty = np.zeros((energy.size, 0), dtype=np.float32)
        return Window(empty, empty.copy(), empty.copy(), energy)

    def check_threshold(self, theta_e: float) -> None:
        """Any threshold >= 0 is a valid cut of the drawn energies."""
        _check_range('theta_e', theta_e, 0.0, 1e4)

    def _energy(self, xy, heading, patterns, trial_of_row, streams: Streams, rows):
        rows = _row_index(rows, streams)
        xy, heading = _check_pose(xy, heading, rows.size)
        tile, n = _dims(self.arena)
        grid = pattern_grid(patterns, n)
        trial = _trials(trial_of_row, rows, streams.n, grid.shape[0])
        obs = np.empty(rows.size, dtype=np.int8)
        energy = np.empty(rows.size)
        if rows.size:
            rows = streams.top_up_for(rows)
            buf, pos = streams.arrays()
            kernels.gamma_rows(arg(xy[:, 0]), arg(xy[:, 1]), arg(grid), arg(trial, np.int64),
                               tile, n, kernels.gamma_vector(self.params), rows, buf, pos, obs,
                               energy)
        return energy


# ---------------------------------------------------------------------------------------------
# accelerometer


@dataclass(frozen=True)
class AccelModelParams:
    """Constants of the synthetic accelerometer (units in the names; m/s^2 as the real data).

    Amplitudes are medians of log-normal per-window draws: the tile vibration's amplitude is
    ``vib_amp_mps2 * exp(vib_sigma_log * Z1) * w`` (w = mean over the contacts of the tiles'
    relative amplitudes, 1 on a fully vibrating tile), the background's
    ``bg_amp_mps2 * exp(bg_sigma_log * Z2)``; both are vertical sinusoids at ``motor_hz`` (with a
    horizontal component ``horizontal_ratio`` times as large), their amplitudes add.
    """

    vib_amp_mps2: float = 4.0
    vib_sigma_log: float = 0.55
    bg_amp_mps2: float = 0.9
    bg_sigma_log: float = 0.45
    pos_sigma_m: float = 0.008
    noise_mps2: float = 0.05
    motor_hz: float = 200.0
    horizontal_ratio: float = 0.25
    contact_half_length_m: float = 0.0165
    contact_half_width_m: float = 0.0125
    gravity_mps2: float = STANDARD_GRAVITY
    lsb_mps2: float = STANDARD_GRAVITY / 16384.0
    edge_max_weight: float = 0.0

    def __post_init__(self):
        for name, lo, hi in (('vib_amp_mps2', 0.0, 100.0), ('vib_sigma_log', 0.0, 3.0),
                             ('bg_amp_mps2', 0.0, 100.0), ('bg_sigma_log', 0.0, 3.0),
                             ('pos_sigma_m', 0.0, 0.1), ('noise_mps2', 0.0, 10.0),
                             ('motor_hz', 0.1, 1e4), ('horizontal_ratio', 0.0, 2.0),
                             ('contact_half_length_m', 0.0, 0.1),
                             ('contact_half_width_m', 0.0, 0.1),
                             ('gravity_mps2', 0.0, 20.0), ('lsb_mps2', 0.0, 1.0),
                             ('edge_max_weight', 0.0, 1.0)):
            _check_range(name, float(getattr(self, name)), lo, hi)

    @classmethod
    def from_dict(cls, d: dict) -> 'AccelModelParams':
        """From a flat dict; an unknown key raises ValueError naming it."""
        allowed = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - allowed)
        if unknown:
            raise ValueError(f'unknown accelerometer model key(s) {unknown}: allowed are '
                             f'{sorted(allowed)}')
        return cls(**{k: float(v) for k, v in d.items()})

    def to_dict(self) -> dict:
        """Flat dict of all fields."""
        return dataclasses.asdict(self)


def load_accel_params(path: str | Path | None = None) -> AccelModelParams:
    """Read the ``params:`` mapping of a model YAML (default: the fitted ``accel_model.yaml``).

    Without that file (before the first fit) the dataclass defaults are returned.
    """
    p = ACCEL_MODEL_YAML if path is None else Path(path)
    if path is None and not p.exists():
        return AccelModelParams()
    with open(p) as fh:
        doc = yaml.safe_load(fh) or {}
    if 'params' not in doc:
        raise ValueError(f'{p}: no "params:" mapping')
    return AccelModelParams.from_dict(doc['params'])


def accel_vector(params: AccelModelParams, sensing: SensingParams) -> np.ndarray:
    """``ap`` of the compiled window model (``kernels.A_*``): the model's constants and the
    robots' detector settings (default threshold ``sensing.theta_e``)."""
    ap = np.zeros(kernels.N_ACCEL)
    for idx, name in ((kernels.A_VIB_AMP, 'vib_amp_mps2'), (kernels.A_VIB_SIGMA, 'vib_sigma_log'),
                      (kernels.A_BG_AMP, 'bg_amp_mps2'), (kernels.A_BG_SIGMA, 'bg_sigma_log'),
                      (kernels.A_POS_SIGMA, 'pos_sigma_m'), (kernels.A_NOISE, 'noise_mps2'),
                      (kernels.A_MOTOR_HZ, 'motor_hz'), (kernels.A_HORIZONTAL, 'horizontal_ratio'),
                      (kernels.A_HALF_L, 'contact_half_length_m'),
                      (kernels.A_HALF_W, 'contact_half_width_m'),
                      (kernels.A_GRAVITY, 'gravity_mps2'), (kernels.A_LSB, 'lsb_mps2'),
                      (kernels.A_EDGE_MAX, 'edge_max_weight')):
        ap[idx] = float(getattr(params, name))
    ap[kernels.A_RATE_HZ] = sensing.rate_hz
    ap[kernels.A_HP1] = sensing.hp_a1
    ap[kernels.A_HP2] = sensing.hp_a2
    ap[kernels.A_HP3] = sensing.hp_a3
    ap[kernels.A_WINDOW_N] = sensing.window_n
    ap[kernels.A_THETA_E] = sensing.theta_e
    return ap


def contact_amplitude(xy, heading, grid: np.ndarray, trial: np.ndarray,
                      params: AccelModelParams, arena: ArenaParams | None = None,
                      z_pos: np.ndarray | None = None) -> np.ndarray:
    """Relative tile amplitude the robot feels (k,): ``kernels.accel_weight`` per pose (its
    four contacts, shifted by ``pos_sigma_m * z_pos``)."""
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    k = xy.shape[0]
    z = np.zeros((k, 2)) if z_pos is None else np.asarray(z_pos, dtype=float).reshape(k, 2)
    tile, n = _dims(arena)
    out = np.empty(k)
    kernels.accel_weights(arg(xy[:, 0]), arg(xy[:, 1]), arg(heading, np.float64),
                          arg(z[:, 0]), arg(z[:, 1]), arg(grid, np.float64),
                          arg(trial, np.int64), tile, n,
                          accel_vector(params, SensingParams()), out)
    return out


def window_signal(amp: np.ndarray, phase: np.ndarray, noise: np.ndarray, t: np.ndarray,
                  params: AccelModelParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Raw (ax, ay, az), each (k, m), m/s^2, of the continuous stream (``AccelStream``):
    gravity on z, vibration, noise, quantisation. ``amp`` (k,) vibration amplitude, ``phase``
    (k,), ``noise`` (k, m, 3) N(0, 1), ``t`` (m,) or (k, m) sample times in s.
    """
    wt = 2.0 * np.pi * params.motor_hz * np.asarray(t, dtype=float) + phase[:, None]
    a = amp[:, None]
    sn = params.noise_mps2
    ax = params.horizontal_ratio * a * np.cos(wt) + sn * noise[..., 0]
    ay = sn * noise[..., 1]
    az = params.gravity_mps2 + a * np.sin(wt) + sn * noise[..., 2]
    if params.lsb_mps2 > 0:
        q = params.lsb_mps2
        ax, ay, az = (np.round(v / q) * q for v in (ax, ay, az))
    return ax, ay, az


def window_amplitude(w: np.ndarray, z_vib: np.ndarray, z_bg: np.ndarray,
                     params: AccelModelParams) -> np.ndarray:
    """Vibration amplitude (k,) m/s^2 from the contact weight ``w`` and the two gains."""
    return (params.vib_amp_mps2 * np.exp(params.vib_sigma_log * z_vib) * w
            + params.bg_amp_mps2 * np.exp(params.bg_sigma_log * z_bg))


def window_length(sensing: SensingParams) -> int:
    """Samples in one sensing window (350 Hz x 0.5 s = 175): ``sensing.window_n``."""
    return int(sensing.window_n)


def _accel_call(xy, heading, grid, trial, ap, idx, buf, pos, store: bool, arena):
    k = idx.size
    tile, n = _dims(arena)
    m = int(ap[kernels.A_WINDOW_N]) if store else 0
    ax, ay, az = (np.empty((k, m), dtype=np.float32) for _ in range(3))
    energy = np.empty(k)
    if k:
        kernels.accel_rows(arg(xy[:, 0]), arg(xy[:, 1]), arg(heading, np.float64),
                           arg(grid, np.float64), arg(trial, np.int64), tile, n, ap, idx, buf,
                           pos, ax, ay, az, energy, bool(store))
    return energy, ax, ay, az


def accel_from_uniforms(xy, heading, grid: np.ndarray, trial: np.ndarray, u: np.ndarray,
                        ap: np.ndarray, store: bool = False, arena: ArenaParams | None = None):
    """The compiled window model from given uniforms ``u`` (k, ACCEL_DRAWS) (the fit's common
    random numbers): ``(energy (k,), ax, ay, az)``, samples float32 (k, m) (m = 0 unless
    ``store``)."""
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    k = xy.shape[0]
    u = arg(u, np.float64)
    if u.shape != (k, kernels.ACCEL_DRAWS):
        raise ValueError(f'uniforms of shape {u.shape}: expected ({k}, {kernels.ACCEL_DRAWS})')
    return _accel_call(xy, heading, grid, trial, ap, np.arange(k, dtype=np.int64), u,
                       np.zeros(k, dtype=np.int64), store, arena)


def _accel_run(xy, heading, patterns, trial_of_row, streams: Streams, rows, ap: np.ndarray,
               arena: ArenaParams | None, store: bool):
    rows = arg(_row_index(rows, streams), np.int64)
    xy, heading = _check_pose(xy, heading, rows.size)
    grid = pattern_grid(patterns, _dims(arena)[1])
    trial = _trials(trial_of_row, rows, streams.n, grid.shape[0])
    if rows.size:
        reps = 1 if rows.size == 1 else int(np.bincount(rows).max())
        streams.top_up(kernels.ACCEL_DRAWS * reps, rows)
    buf, pos = streams.arrays()
    return _accel_call(xy, heading, grid, trial, ap, rows, buf, pos, store, arena)


def synth_window(xy, heading, patterns, trial_of_row, streams: Streams, rows,
                 params: AccelModelParams | None = None, sensing: SensingParams | None = None,
                 arena: ArenaParams | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Raw accelerometer window (ax, ay, az), each float32 (k, window_n) m/s^2, for robots at
    rest at a pose (``kernels.accel_window``; ``ACCEL_DRAWS`` uniforms per row)."""
    params = load_accel_params() if params is None else params
    sensing = SensingParams() if sensing is None else sensing
    _, ax, ay, az = _accel_run(xy, heading, patterns, trial_of_row, streams, rows,
                               accel_vector(params, sensing), arena, True)
    return ax, ay, az


class AccelerometerSensor:
    """Synthesised accelerometer window -> high-pass -> RMS -> theta_E (``sensing.theta_e``),
    compiled (``kernels.accel_window``; the batch engine's trial loop calls it too)."""

    name = 'accelerometer'

    def __init__(self, params: AccelModelParams | None = None,
                 sensing: SensingParams | None = None, arena: ArenaParams | None = None):
        self.params = load_accel_params() if params is None else params
        self.sensing = SensingParams() if sensing is None else sensing
        self.arena = arena
        self.vector = accel_vector(self.params, self.sensing)

    def observe(self, xy, heading, patterns, trial_of_row, streams: Streams, rows,
                theta_e: float | None = None):
        """Energy of a synthetic window at each pose (float32 samples, as the IMU gives them)
        through the robot's detector, thresholded at ``theta_e`` (None: ``sensing.theta_e``)."""
        th = self.sensing.theta_e if theta_e is None else theta_e
        self.check_threshold(th)
        energy, *_ = _accel_run(xy, heading, patterns, trial_of_row, streams, rows,
                                self.vector, self.arena, False)
        return observation(energy, th), energy

    def window(self, xy, heading, patterns, trial_of_row, streams: Streams, rows,
               sensing: SensingParams | None = None) -> Window:
        """The synthetic raw window, float32 (the model's own ``sensing``: the robots'
        detector settings, given at construction); the same draws as ``observe``."""
        _, ax, ay, az = _accel_run(xy, heading, patterns, trial_of_row, streams, rows,
                                   self.vector, self.arena, True)
        return Window(ax, ay, az, np.full(ax.shape[0], np.nan))

    def check_threshold(self, theta_e: float) -> None:
        """Any threshold >= 0 cuts the detector's energies."""
        _check_range('theta_e', theta_e, 0.0, 1e4)


class AccelStream:
    """Continuous raw accelerometer samples for ``n`` rows: the sim node's IMU.

    The vibration is a sinusoid continuous in absolute time (a phase per row, drawn at the first
    call); the window gains and the contact position error of a row are redrawn whenever it comes
    to rest (``moving`` goes from True to False) and at its first call, since they stand for how
    the robot happens to sit on the plate. Noise is white per sample.

    Draws per row: 5 uniforms at its first call (gains, position error, phase), 4 at each new
    rest, then 3 per sample.
    """

    def __init__(self, n: int, params: AccelModelParams | None = None,
                 sensing: SensingParams | None = None, arena: ArenaParams | None = None):
        if n < 1:
            raise ValueError(f'n={n} is out of range: must be >= 1')
        self.params = load_accel_params() if params is None else params
        self.sensing = SensingParams() if sensing is None else sensing
        self.arena = arena
        self._started = np.zeros(n, dtype=bool)
        self._moving = np.ones(n, dtype=bool)
        self._z = np.zeros((n, 4))  # z_vib, z_bg, z_pos x, z_pos y
        self._phase = np.zeros(n)

    def samples(self, xy, heading, patterns, trial_of_row, streams: Streams, rows,
                t0, n_samples: int, moving=False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Next ``n_samples`` raw samples (ax, ay, az), each (k, n_samples) m/s^2.

        ``t0`` (scalar or (k,)) is the time of the first sample in s; samples are
        ``1 / rate_hz`` apart. ``moving`` (bool or (k,)) says whether each robot is driving.
        """
        rows = _row_index(rows, streams)
        k = rows.size
        xy, heading = _check_pose(xy, heading, k)
        moving = np.broadcast_to(np.asarray(moving, dtype=bool), (k,))
        _, n = _dims(self.arena)
        grid = pattern_grid(patterns, n)
        trial = _trials(trial_of_row, rows, streams.n, grid.shape[0])
        first = ~self._started[rows]
        if first.any():
            u = _uniform_block(streams, rows[first], 5)
            self._z[rows[first]] = _normal(u[:, :4])
            self._phase[rows[first]] = 2.0 * np.pi * u[:, 4]
            self._started[rows[first]] = True
        rest = (~first) & self._moving[rows] & ~moving
        if rest.any():
            self._z[rows[rest]] = _normal(_uniform_block(streams, rows[rest], 4))
        self._moving[rows] = moving
        noise = _uniform_block(streams, rows, 3 * int(n_samples))
        noise = _normal(noise).reshape(k, int(n_samples), 3)
        z = self._z[rows]
        w = contact_amplitude(xy, heading, grid, trial, self.params, self.arena, z[:, 2:4])
        amp = window_amplitude(w, z[:, 0], z[:, 1], self.params)
        t = (np.broadcast_to(np.asarray(t0, dtype=float), (k,))[:, None]
             + np.arange(int(n_samples)) / self.sensing.rate_hz)
        return window_signal(amp, self._phase[rows], noise, t, self.params)


SENSOR_MODELS: dict[str, type] = {
    'ideal': IdealSensor,
    'gamma': GammaSensor,
    'accelerometer': AccelerometerSensor,
}


def make_sensor(name: str, **kwargs) -> SensorModel:
    """Sensor model ``name`` from ``SENSOR_MODELS``, constructed with ``kwargs``."""
    try:
        cls = SENSOR_MODELS[name]
    except KeyError:
        raise ValueError(f'sensor model {name!r} is unknown: allowed are '
                         f'{sorted(SENSOR_MODELS)}') from None
    return cls(**kwargs)
