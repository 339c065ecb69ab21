"""theta_E calibration against recorded vibration samples (issue #9; the paper's Fig. 5).

Each sample's energy E is joined with the type of the tile the robot stood on (its tracked
position, world.txt convention). For every theta_E on a grid (0.025 by default, as the paper):

- observation O = E > theta_E (the robot's rule, ``swarm_robot.core.vibration.observation``);
- false positives FP = O = 1 on a still tile, false negatives FN = O = 0 on a vibrating tile;
- fill estimate f = mean(O) over all samples (what a swarm pooling every own observation with
  a flat prior converges to) and the fill-ratio error |f - f*|, f* = the world's fill ratio
  (12/25 = 0.48 for the real arena) unless given.

Two calibrated values: ``theta_fp_eq_fn`` (the grid value where FP and FN are closest; ties go to
the smaller FP + FN, then the smaller theta) and ``theta_min_fill_error`` (least |f - f*|, ties to
the smaller theta). Maps of FP and FN per tile and over a fine grid, and FP / FN rates by the
sample's distance to the nearest edge with a tile of the other type, show where false
observations come from.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np
from scipy.stats import mannwhitneyu

from swarm_analysis.core.realdata import SampleRecords, tile_of, vibrating

DEFAULT_BANDS_M = (0.0, 0.01, 0.02, 0.03, 0.05, np.inf)


def threshold_grid(lo: float = 0.5, hi: float = 3.0, step: float = 0.025) -> np.ndarray:
    """theta values lo, lo + step, ..., hi (inclusive), rounded to 10 decimals."""
    if not (step > 0):
        raise ValueError(f'step={step} is out of range: must be > 0')
    if not (hi >= lo):
        raise ValueError(f'hi={hi} is out of range: must be >= lo={lo}')
    n = int(np.floor((hi - lo) / step + 1e-9)) + 1
    return np.round(lo + step * np.arange(n), 10)


@dataclass(frozen=True)
class ThresholdSweep:
    """FP, FN and fill-ratio error per theta (arrays of one length)."""

    theta: np.ndarray
    fp: np.ndarray
    fn: np.ndarray
    n_pos: np.ndarray
    fill_est: np.ndarray
    fill_error: np.ndarray
    f_star: float
    n: int
    n_vib: int

    def rows(self) -> list[dict[str, float]]:
        """One dict per theta, for JSON / CSV."""
        return [{'theta': float(t), 'fp': int(a), 'fn': int(b), 'fp_plus_fn': int(a + b),
                 'n_pos': int(p), 'fill_est': float(f), 'fill_error': float(e)}
                for t, a, b, p, f, e in zip(self.theta, self.fp, self.fn, self.n_pos,
                                            self.fill_est, self.fill_error)]


def sweep_threshold(energy, vib, f_star: float, thetas=None) -> ThresholdSweep:
    """FP / FN / |f - f*| for each theta in ``thetas`` (default ``threshold_grid()``).

    Samples with a NaN energy are left out.
    """
    energy = np.asarray(energy, dtype=float).reshape(-1)
    vib = np.asarray(vib, dtype=bool).reshape(-1)
    if energy.shape != vib.shape:
        raise ValueError(f'energy {energy.shape} and vib {vib.shape} differ in length')
    if not (0.0 <= f_star <= 1.0):
        raise ValueError(f'f_star={f_star} is out of range: must be in [0, 1]')
    ok = np.isfinite(energy)
    energy, vib = energy[ok], vib[ok]
    if energy.size == 0:
        raise ValueError('no samples with an energy value')
    thetas = threshold_grid() if thetas is None else np.asarray(thetas, dtype=float)
    pos = energy[None, :] > thetas[:, None]  # (n_theta, n)
    fp = (pos & ~vib[None, :]).sum(axis=1)
    fn = (~pos & vib[None, :]).sum(axis=1)
    n_pos = pos.sum(axis=1)
    fill = n_pos / energy.size
    return ThresholdSweep(theta=thetas, fp=fp, fn=fn, n_pos=n_pos, fill_est=fill,
                          fill_error=np.abs(fill - f_star), f_star=float(f_star),
                          n=int(energy.size), n_vib=int(vib.sum()))


def theta_fp_eq_fn(sweep: ThresholdSweep) -> float:
    """Grid theta where |FP - FN| is least (ties: least FP + FN, then smallest theta)."""
    key = np.lexsort((sweep.theta, sweep.fp + sweep.fn, np.abs(sweep.fp - sweep.fn)))
    return float(sweep.theta[key[0]])


def theta_fp_eq_fn_interp(sweep: ThresholdSweep) -> float:
    """theta where FP - FN crosses 0, by linear interpolation between grid values (NaN: none)."""
    d = (sweep.fp - sweep.fn).astype(float)
    if np.any(d == 0):
        return float(sweep.theta[np.flatnonzero(d == 0)[0]])
    s = np.flatnonzero(np.sign(d[:-1]) != np.sign(d[1:]))
    if s.size == 0:
        return float('nan')
    i = s[0]
    return float(sweep.theta[i] + (sweep.theta[i + 1] - sweep.theta[i]) * d[i] / (d[i] - d[i + 1]))


def theta_min_fill_error(sweep: ThresholdSweep) -> float:
    """Grid theta with the least |f - f*| (ties: smallest theta)."""
    key = np.lexsort((sweep.theta, np.round(sweep.fill_error, 12)))
    return float(sweep.theta[key[0]])


def _tile_rects(size_m: float, n: int):
    t = size_m / n
    rows, cols = np.meshgrid(np.arange(n), np.arange(n), indexing='ij')
    x0 = cols * t
    y0 = (n - 1 - rows) * t
    return rows.ravel(), cols.ravel(), x0.ravel(), y0.ravel(), t


def distance_to_other_type(x, y, world, size_m: float = 1.0) -> np.ndarray:
    """Distance (m) from each point to the nearest tile whose type differs from its own tile's.

    ``inf`` if every tile has the same type. The point's own tile is that of ``tile_of``.
    """
    world = np.asarray(world, dtype=bool)
    n = world.shape[0]
    x = np.asarray(x, dtype=float).reshape(-1)
    y = np.asarray(y, dtype=float).reshape(-1)
    col, row = tile_of(x, y, size_m, n)
    own = world[row, col]
    rows, cols, x0, y0, t = _tile_rects(size_m, n)
    dx = np.maximum(np.maximum(x0[None, :] - x[:, None], x[:, None] - (x0[None, :] + t)), 0.0)
    dy = np.maximum(np.maximum(y0[None, :] - y[:, None], y[:, None] - (y0[None, :] + t)), 0.0)
    d = np.hypot(dx, dy)  # (k, n*n)
    other = world[rows, cols][None, :] != own[:, None]
    d = np.where(other, d, np.inf)
    return d.min(axis=1)


def distance_to_edge(x, y, size_m: float = 1.0, tiles_per_side: int = 5) -> np.ndarray:
    """Distance (m) to the nearest edge between two tiles (the arena's walls do not count)."""
    t = size_m / tiles_per_side
    lines = t * np.arange(1, tiles_per_side)
    x = np.asarray(x, dtype=float).reshape(-1)
    y = np.asarray(y, dtype=float).reshape(-1)
    if lines.size == 0:
        return np.full(x.size, np.inf)
    dx = np.abs(x[:, None] - lines[None, :]).min(axis=1)
    dy = np.abs(y[:, None] - lines[None, :]).min(axis=1)
    return np.minimum(dx, dy)


def separation_auc(energy, vib) -> float:
    """P(E of a vibrating-tile sample > E of a still-tile sample) (Mann-Whitney AUC)."""
    energy = np.asarray(energy, dtype=float)
    vib = np.asarray(vib, dtype=bool)
    a, b = energy[vib], energy[~vib]
    if a.size == 0 or b.size == 0:
        return float('nan')
    return float(mannwhitneyu(a, b).statistic / (a.size * b.size))


def row_convention_check(records: SampleRecords, world) -> dict[str, float]:
    """AUC of the energies by tile type with the world.txt row mapping and with rows from y = 0.

    With the right mapping vibrating-tile energies are clearly larger (AUC near 0.9 on the real
    runs); rows counted from y = 0 mix the types up (AUC near 0.5 or below).
    """
    world = np.asarray(world, dtype=bool)
    n = records.tiles_per_side
    vib = vibrating(records, world)
    flipped = world[(n - 1 - records.row).astype(np.int64), records.col.astype(np.int64)]
    return {'auc': separation_auc(records.energy, vib),
            'auc_rows_from_y0': separation_auc(records.energy, flipped)}


@dataclass(frozen=True)
class FalseMaps:
    """Where the false observations are, at one theta."""

    theta: float
    fp_tiles: np.ndarray  # (n, n) [row, col]
    fn_tiles: np.ndarray
    samples_tiles: np.ndarray
    bin_m: float
    fp_fine: np.ndarray  # (nb, nb) indexed [iy, ix], iy from y = 0
    fn_fine: np.ndarray
    samples_fine: np.ndarray


def false_maps(records: SampleRecords, vib, theta: float, bin_m: float = 0.02) -> FalseMaps:
    """FP / FN counts per tile and per ``bin_m`` square at ``theta``."""
    vib = np.asarray(vib, dtype=bool)
    ok = np.isfinite(records.energy)
    pos = records.energy > theta
    fp = ok & pos & ~vib
    fn = ok & ~pos & vib
    n = records.tiles_per_side
    nb = int(round(records.size_m / bin_m))

    def per_tile(mask):
        m = np.zeros((n, n), dtype=np.int64)
        np.add.at(m, (records.row[mask].astype(np.int64), records.col[mask].astype(np.int64)), 1)
        return m

    def fine(mask):
        ix = np.clip((records.x[mask] / bin_m).astype(np.int64), 0, nb - 1)
        iy = np.clip((records.y[mask] / bin_m).astype(np.int64), 0, nb - 1)
        m = np.zeros((nb, nb), dtype=np.int64)
        np.add.at(m, (iy, ix), 1)
        return m

    return FalseMaps(theta=float(theta), fp_tiles=per_tile(fp), fn_tiles=per_tile(fn),
                     samples_tiles=per_tile(ok), bin_m=float(bin_m), fp_fine=fine(fp),
                     fn_fine=fine(fn), samples_fine=fine(ok))


def edge_band_table(d_other, energy, vib, theta: float,
                    bands: Sequence[float] = DEFAULT_BANDS_M) -> list[dict[str, Any]]:
    """FP / FN counts and rates per band of distance to the nearest other-type tile."""
    d_other = np.asarray(d_other, dtype=float)
    energy = np.asarray(energy, dtype=float)
    vib = np.asarray(vib, dtype=bool)
    pos = energy > theta
    out = []
    for lo, hi in zip(bands[:-1], bands[1:]):
        m = (d_other >= lo) & (d_other < hi) & np.isfinite(energy)
        nv, ns = int((m & vib).sum()), int((m & ~vib).sum())
        fp, fn = int((m & pos & ~vib).sum()), int((m & ~pos & vib).sum())
        out.append({'d_lo_m': float(lo), 'd_hi_m': float(hi), 'n_vib': nv, 'n_still': ns,
                    'fp': fp, 'fn': fn, 'fp_rate': fp / ns if ns else float('nan'),
                    'fn_rate': fn / nv if nv else float('nan')})
    return out


@dataclass(frozen=True)
class CalibrationResult:
    """Everything ``calibrate-threshold`` reports."""

    sweep: ThresholdSweep
    theta_fp_eq_fn: float
    theta_fp_eq_fn_interp: float
    theta_min_fill_error: float
    maps: FalseMaps
    edge_bands: list
    row_convention: dict

    def at(self, theta: float) -> dict[str, Any]:
        """The sweep row of grid value ``theta``."""
        i = int(np.argmin(np.abs(self.sweep.theta - theta)))
        return self.sweep.rows()[i]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (the whole sweep included)."""
        s = self.sweep
        return {
            'theta_fp_eq_fn': self.theta_fp_eq_fn,
            'theta_fp_eq_fn_interp': self.theta_fp_eq_fn_interp,
            'theta_min_fill_error': self.theta_min_fill_error,
            'at_theta_fp_eq_fn': self.at(self.theta_fp_eq_fn),
            'at_theta_min_fill_error': self.at(self.theta_min_fill_error),
            'f_star': s.f_star, 'n_samples': s.n, 'n_vib': s.n_vib,
            'row_convention': self.row_convention,
            'maps': {'theta': self.maps.theta, 'fp_tiles': self.maps.fp_tiles.tolist(),
                     'fn_tiles': self.maps.fn_tiles.tolist(),
                     'samples_tiles': self.maps.samples_tiles.tolist(),
                     'tiles_index': '[row][col], row = n - 1 - floor(y / tile)'},
            'edge_bands': self.edge_bands,
            'sweep': s.rows(),
        }


def calibrate(records: SampleRecords, world, thetas=None, f_star: float | None = None,
              map_theta: float | None = None, bands: Sequence[float] = DEFAULT_BANDS_M,
              bin_m: float = 0.02) -> CalibrationResult:
    """Sweep theta over ``records`` on ``world`` and locate the false observations.

    ``f_star`` defaults to the world's fill ratio; the maps and the band table are made at
    ``map_theta`` (default: the FP = FN grid value).
    """
    world = np.asarray(world, dtype=bool)
    vib = vibrating(records, world)
    f_star = float(world.mean()) if f_star is None else float(f_star)
    sweep = sweep_threshold(records.energy, vib, f_star, thetas)
    t_eq = theta_fp_eq_fn(sweep)
    theta_map = t_eq if map_theta is None else float(map_theta)
    d_other = distance_to_other_type(records.x, records.y, world, records.size_m)
    return CalibrationResult(
        sweep=sweep, theta_fp_eq_fn=t_eq, theta_fp_eq_fn_interp=theta_fp_eq_fn_interp(sweep),
        theta_min_fill_error=theta_min_fill_error(sweep),
        maps=false_maps(records, vib, theta_map, bin_m),
        edge_bands=edge_band_table(d_other, records.energy, vib, theta_map, bands),
        row_convention=row_convention_check(records, world))


# ---------------------------------------------------------------------------------------------
# figures (matplotlib, Agg)


def _draw_tiles(ax, world, size_m: float):
    from matplotlib.patches import Rectangle
    n = world.shape[0]
    t = size_m / n
    for r in range(n):
        for c in range(n):
            ax.add_patch(Rectangle((c * t, (n - 1 - r) * t), t, t,
                                   facecolor='0.80' if world[r, c] else 'white',
                                   edgecolor='0.5', lw=0.6, zorder=0))
    ax.set_xlim(0, size_m)
    ax.set_ylim(0, size_m)
    ax.set_aspect('equal')
    ax.set_xlabel('x (m)')
    ax.set_ylabel('y (m)')


def plot_calibration(result: CalibrationResult, records: SampleRecords, world,
                     out_dir: str | Path) -> list[Path]:
    """Paper-style figures (PNG + PDF): sweep (a, b), FP / FN maps (c, d), energy histograms."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    world = np.asarray(world, dtype=bool)
    s = result.sweep
    written: list[Path] = []

    def save(fig, name):
        for ext in ('png', 'pdf'):
            p = out / f'{name}.{ext}'
            fig.savefig(p, dpi=150, bbox_inches='tight')
            written.append(p)
        plt.close(fig)

    fig, axes = plt.subplots(1, 2, figsize=(9, 3.4), layout='constrained')
    axes[0].plot(s.theta, s.fill_error, 'k.-', ms=3)
    axes[0].axvline(result.theta_min_fill_error, color='C1', ls='--',
                    label=f'min at {result.theta_min_fill_error:.3f}')
    axes[0].set_xlabel(r'$\theta_E$ (m/s$^2$)')
    axes[0].set_ylabel(r'$|f - f^*|$')
    axes[0].set_title(r'(a) fill-ratio error vs $\theta_E$')
    axes[0].legend(fontsize=8)
    axes[1].plot(s.theta, s.fp + s.fn, 'k.-', ms=3, label='FP + FN')
    axes[1].plot(s.theta, s.fp, 'C3-', label='FP')
    axes[1].plot(s.theta, s.fn, 'C0-', label='FN')
    axes[1].axvline(result.theta_fp_eq_fn, color='C1', ls='--',
                    label=f'FP = FN at {result.theta_fp_eq_fn:.3f}')
    axes[1].set_xlabel(r'$\theta_E$ (m/s$^2$)')
    axes[1].set_ylabel('false observations')
    axes[1].set_title(r'(b) false observations vs $\theta_E$')
    axes[1].legend(fontsize=8)
    save(fig, 'calibration_sweep')

    m = result.maps
    vib = vibrating(records, world)
    pos = records.energy > m.theta
    fp = pos & ~vib
    fn = ~pos & vib & np.isfinite(records.energy)
    fig, axes = plt.subplots(1, 2, figsize=(9, 4.4), layout='constrained')
    n = world.shape[0]
    t = records.size_m / n
    for ax, mask, tiles, title, color in ((axes[0], fp, m.fp_tiles, '(c) false positives', 'C3'),
                                          (axes[1], fn, m.fn_tiles, '(d) false negatives',
                                           'C0')):
        _draw_tiles(ax, world, records.size_m)
        ax.scatter(records.x[mask], records.y[mask], s=4, c=color, alpha=0.6, lw=0)
        for r in range(n):
            for c in range(n):
                ax.text((c + 0.5) * t, (n - 1 - r + 0.5) * t, str(tiles[r, c]), ha='center',
                        va='center', fontsize=8, color='k',
                        bbox={'facecolor': 'white', 'alpha': 0.6, 'lw': 0, 'pad': 1})
        ax.set_title(f'{title} at ' + r'$\theta_E$' + f' = {m.theta:.3f} (n = {int(mask.sum())})')
    save(fig, 'calibration_maps')

    fig, ax = plt.subplots(figsize=(5, 3.4), layout='constrained')
    e = records.energy
    bins = np.linspace(0, np.nanpercentile(e, 99.5), 60)
    ax.hist(e[~vib], bins=bins, alpha=0.6, label='still tile', color='C0', density=True)
    ax.hist(e[vib], bins=bins, alpha=0.6, label='vibrating tile', color='C3', density=True)
    ax.axvline(result.theta_fp_eq_fn, color='k', ls='--', lw=1)
    ax.set_xlabel('energy E (m/s$^2$)')
    ax.set_ylabel('density')
    ax.legend(fontsize=8)
    save(fig, 'energy_by_tile_type')
    return written
