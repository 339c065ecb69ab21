"""Sim-vs-real similarity: the paper's three Pearson correlations (Section 4, Fig. 4).

Between two sets of sample records (real runs, simulated runs, live trials, all
``SampleRecords``), Pearson's r of:

1. the sample distribution over tiles: the share of samples on each of the n x n tiles
   (n * n values, tile index row * n + col);
2. the time between consecutive samples of one robot: a histogram of the gaps, probability per
   bin, bins of ``time_bin_s`` (default 0.5 s) from 0 to ``time_max_s`` (default 15 s);
3. the distance between consecutive sample positions of one robot: a histogram, probability per
   bin, bins of ``dist_bin_m`` (default 0.01 m) from 0 to ``dist_max_m`` (default 0.30 m).

A fourth measure, ours and not the paper's: Pearson r of the histogram of the samples' distance
to the nearest wall (bins of ``wall_bin_m``, default 0.025 m, up to 0.5 m). Reason: the share per
tile is nearly uniform on the real arena, so between two independent real runs (CAL_1 vs CAL_2)
its r is about 0 (-0.006): counting noise, not a disagreement. The wall-distance histogram has
the structure the walk and the collision avoidance create (few samples in the first 2.5 cm, a
peak just beyond), and two real runs agree on it (r = 0.98).

Consecutive means consecutive in time within one run and one robot. Both sides use the same bin
edges; every bin in the range counts (also those empty on both sides), values past the last edge
are left out and counted in ``*_outside``; probabilities are over all gaps of that side, so an
outside share lowers the histogram's mass. The default ranges hold > 99 % of the gaps of the real
calibration runs (their tracker runs at ~4.5 frames/s, so real sample times are quantised to
~0.22 s; bins much finer than that would correlate the frame grid, not the walk).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import pearsonr

from swarm_analysis.core.realdata import SampleRecords


def bin_edges(bin_width: float, max_value: float) -> np.ndarray:
    """Edges 0, w, 2 w, ..., up to ``max_value`` (inclusive when it is a multiple of w)."""
    if not (bin_width > 0):
        raise ValueError(f'bin_width={bin_width} is out of range: must be > 0')
    if not (max_value >= bin_width):
        raise ValueError(f'max_value={max_value} is out of range: must be >= bin_width '
                         f'({bin_width})')
    n = int(np.floor(max_value / bin_width + 1e-9))
    return np.round(bin_width * np.arange(n + 1), 10)


def tile_distribution(records: SampleRecords) -> np.ndarray:
    """Share of samples on each tile, (n * n,), index row * n + col."""
    n = records.tiles_per_side
    idx = records.row.astype(np.int64) * n + records.col.astype(np.int64)
    counts = np.bincount(idx, minlength=n * n).astype(float)
    total = counts.sum()
    return counts / total if total else counts


def wall_distance(records: SampleRecords) -> np.ndarray:
    """Distance (m) of each sample to the nearest arena wall."""
    L = records.size_m
    return np.minimum.reduce([records.x, L - records.x, records.y, L - records.y])


def consecutive_gaps(records: SampleRecords) -> tuple[np.ndarray, np.ndarray]:
    """(time gaps s, distances m) between consecutive samples of each robot in each run."""
    order = np.lexsort((records.t, records.robot, records.run))
    run, rob = records.run[order], records.robot[order]
    t, x, y = records.t[order], records.x[order], records.y[order]
    same = (run[1:] == run[:-1]) & (rob[1:] == rob[:-1])
    dt = np.diff(t)[same]
    dd = np.hypot(np.diff(x), np.diff(y))[same]
    return dt, dd


def histogram_prob(values, edges) -> tuple[np.ndarray, int]:
    """Probability per bin (count / all values) and the number of values outside the edges."""
    values = np.asarray(values, dtype=float)
    counts, _ = np.histogram(values, bins=edges)
    n = values.size
    outside = int(n - counts.sum())
    return (counts / n if n else counts.astype(float)), outside


def pearson_r(a, b) -> float:
    """Pearson's r of two equal-length vectors; NaN if either is constant."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if a.shape != b.shape:
        raise ValueError(f'vectors of shapes {a.shape} and {b.shape} cannot be correlated')
    if a.size < 2 or np.all(a == a[0]) or np.all(b == b[0]):
        return float('nan')
    return float(pearsonr(a, b).statistic)


@dataclass(frozen=True)
class SimilarityResult:
    """The three correlations, with the vectors they were computed from."""

    r_tiles: float
    r_time: float
    r_dist: float
    r_wall: float
    tiles_real: np.ndarray
    tiles_sim: np.ndarray
    time_edges: np.ndarray
    time_real: np.ndarray
    time_sim: np.ndarray
    dist_edges: np.ndarray
    dist_real: np.ndarray
    dist_sim: np.ndarray
    wall_edges: np.ndarray
    wall_real: np.ndarray
    wall_sim: np.ndarray
    counts: dict = field(default_factory=dict)

    def to_dict(self, vectors: bool = True) -> dict[str, Any]:
        """JSON-ready summary (``vectors``: include the histograms)."""
        d: dict[str, Any] = {'r_tiles': self.r_tiles, 'r_time_between_samples': self.r_time,
                             'r_distance_between_samples': self.r_dist,
                             'r_wall_distance': self.r_wall,
                             'binning': {'tiles': 'share of samples per tile, index row*n+col',
                                         'time_bin_s': float(self.time_edges[1]
                                                             - self.time_edges[0]),
                                         'time_max_s': float(self.time_edges[-1]),
                                         'dist_bin_m': float(self.dist_edges[1]
                                                             - self.dist_edges[0]),
                                         'dist_max_m': float(self.dist_edges[-1]),
                                         'wall_bin_m': float(self.wall_edges[1]
                                                             - self.wall_edges[0]),
                                         'wall_max_m': float(self.wall_edges[-1]),
                                         'histogram': 'probability per bin over all gaps; '
                                                      'values past the last edge left out'},
                             'counts': self.counts}
        if vectors:
            d['vectors'] = {k: getattr(self, k).tolist() for k in (
                'tiles_real', 'tiles_sim', 'time_edges', 'time_real', 'time_sim', 'dist_edges',
                'dist_real', 'dist_sim', 'wall_edges', 'wall_real', 'wall_sim')}
        return d


def compare(real: SampleRecords, sim: SampleRecords, time_bin_s: float = 0.5,
            time_max_s: float = 15.0, dist_bin_m: float = 0.01,
            dist_max_m: float = 0.30, wall_bin_m: float = 0.025,
            wall_max_m: float = 0.5) -> SimilarityResult:
    """The paper's three similarity measures (and the wall-distance one) of two record sets."""
    if real.tiles_per_side != sim.tiles_per_side or real.size_m != sim.size_m:
        raise ValueError('real and simulated records come from different arenas')
    te = bin_edges(time_bin_s, time_max_s)
    de = bin_edges(dist_bin_m, dist_max_m)
    tr, ts = tile_distribution(real), tile_distribution(sim)
    dt_r, dd_r = consecutive_gaps(real)
    dt_s, dd_s = consecutive_gaps(sim)
    hr_t, out_rt = histogram_prob(dt_r, te)
    hs_t, out_st = histogram_prob(dt_s, te)
    hr_d, out_rd = histogram_prob(dd_r, de)
    hs_d, out_sd = histogram_prob(dd_s, de)
    we = bin_edges(wall_bin_m, wall_max_m)
    hr_w, _ = histogram_prob(wall_distance(real), we)
    hs_w, _ = histogram_prob(wall_distance(sim), we)
    counts = {'samples_real': len(real), 'samples_sim': len(sim), 'gaps_real': int(dt_r.size),
              'gaps_sim': int(dt_s.size), 'time_outside_real': out_rt,
              'time_outside_sim': out_st, 'dist_outside_real': out_rd,
              'dist_outside_sim': out_sd}
    return SimilarityResult(r_tiles=pearson_r(tr, ts), r_time=pearson_r(hr_t, hs_t),
                            r_dist=pearson_r(hr_d, hs_d), r_wall=pearson_r(hr_w, hs_w),
                            tiles_real=tr, tiles_sim=ts,
                            time_edges=te, time_real=hr_t, time_sim=hs_t, dist_edges=de,
                            dist_real=hr_d, dist_sim=hs_d, wall_edges=we, wall_real=hr_w,
                            wall_sim=hs_w, counts=counts)


# The paper's calibration runs: 5 robots, u-, [gamma, gamma0, tau, theta_c] =
# [5000, 2000, 1500, 60]; collision avoidance counted inside tau (description.txt of the real
# data); no decision ends a run early (the real runs lasted 20 min whatever the robots decided).
CALIBRATION_RUN = {'gamma_ms': 5000.0, 'gamma0_ms': 2000.0, 'tau_ms': 1500.0,
                   'theta_c_mm': 60.0, 'strategy': 'none', 'ca_in_tau': True,
                   'theta_o': 10 ** 9}


def simulate_samples(overrides: dict | None = None, seed: int = 0, trials: int = 3,
                     t_end_s: float = 1200.0, pattern_file: str | None = None,
                     sensor: str = 'accelerometer', n_robots: int = 5,
                     physical: dict | None = None) -> SampleRecords:
    """Sample records of batch-engine runs of the calibration set-up.

    Robot parameters are ``CALIBRATION_RUN``, then ``physical['robot']`` (the fitted
    physical-robot model, ``swarm-analysis fit-physical``), then ``overrides`` (flat names of
    ``swarm_robot.core.params``) on the paper preset. ``physical['world']`` sets fields of the
    world's ``body`` (e.g. the speed factor range), ``tof`` and ``arena``;
    ``physical['tracker']['frame_s']`` puts the sample times on the tracker's frame grid (from
    t = 0, as the real runs' timestamps). Trials 0..trials-1 of ``seed``.
    """
    import dataclasses

    from swarm_analysis.core.physical import on_frame_grid
    from swarm_analysis.core.realdata import records_from_batch
    from swarm_robot.core.params import config_from_dict
    from swarm_sim.core.batch import run_batch
    from swarm_sim.core.world import WorldConfig

    physical = physical or {}
    params = dict(CALIBRATION_RUN)
    params.update(physical.get('robot', {}))
    params.update(overrides or {})
    cfg = config_from_dict(params)
    world = WorldConfig(n_robots=n_robots, pattern_file=pattern_file, sensor=sensor)
    for part in WorldConfig.PARTS:          # arena, body, tof: named fields of each
        fields = physical.get('world', {}).get(part)
        if fields:
            world = dataclasses.replace(world, **{part: dataclasses.replace(
                getattr(world, part), **fields)})
    res = run_batch(cfg, seed, trials, world, t_end=t_end_s, log_samples=True)
    rec = records_from_batch(res.records, world.arena.size_m, world.arena.tiles_per_side)
    frame_s = physical.get('tracker', {}).get('frame_s')
    if frame_s:
        rec = dataclasses.replace(rec, t=on_frame_grid(rec.t, float(frame_s), 0.0))
    return rec


EDGE_NEAR_M = 0.02
EDGE_FAR_M = 0.05


def edge_report(real: SampleRecords, sim: SampleRecords, world: np.ndarray, theta_real: float,
                theta_sim: float) -> dict:
    """Misclassification near tile edges, real vs simulated: the share of samples with the
    wrong observation within ``EDGE_NEAR_M`` (2 cm) of a tile of the other type and beyond
    ``EDGE_FAR_M`` (5 cm); real observations are E > ``theta_real`` (the CSV has none), the
    simulated ones E > ``theta_sim`` where energies exist (else the logged observation).
    And the two-sample KS test of vibrating-tile energies within 2 cm of an edge."""
    from scipy.stats import ks_2samp

    from swarm_analysis.core.calibration import distance_to_other_type
    from swarm_analysis.core.realdata import vibrating

    out: dict = {'near_m': EDGE_NEAR_M, 'far_m': EDGE_FAR_M, 'theta_real': theta_real,
                 'theta_sim': theta_sim}
    parts = {}
    for name, rec, th in (('real', real, theta_real), ('sim', sim, theta_sim)):
        vib = vibrating(rec, world)
        d = distance_to_other_type(rec.x, rec.y, world, rec.size_m)
        has_e = np.isfinite(rec.energy)
        obs = np.where(has_e, rec.energy > th, rec.obs == 1)
        wrong = obs != vib
        parts[name] = (vib, d, rec.energy)
        near, far = d < EDGE_NEAR_M, d >= EDGE_FAR_M
        out[name] = {'error_near': float(wrong[near].mean()) if near.any() else None,
                     'error_far': float(wrong[far].mean()) if far.any() else None,
                     'n_near': int(near.sum()), 'n_far': int(far.sum())}
    (vr, dr, er), (vs, ds, es) = parts['real'], parts['sim']
    a = er[vr & (dr < EDGE_NEAR_M)]
    b = es[vs & (ds < EDGE_NEAR_M)]
    a, b = a[np.isfinite(a)], b[np.isfinite(b)]
    if a.size and b.size:
        ks = ks_2samp(b, a)
        out['ks_vibrating_near'] = {'statistic': float(ks.statistic), 'p': float(ks.pvalue),
                                    'n_real': int(a.size), 'n_sim': int(b.size),
                                    'median_real': float(np.median(a)),
                                    'median_sim': float(np.median(b))}
    return out


def plot_similarity(result: SimilarityResult, out_dir: str | Path, n: int = 5,
                    labels: tuple[str, str] = ('real', 'simulated')) -> list[Path]:
    """Figures (PNG + PDF): tile distributions side by side, gap histograms overlaid."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []

    def save(fig, name):
        for ext in ('png', 'pdf'):
            p = out / f'{name}.{ext}'
            fig.savefig(p, dpi=150, bbox_inches='tight')
            written.append(p)
        plt.close(fig)

    fig, axes = plt.subplots(1, 2, figsize=(8, 3.8), layout='constrained')
    vmax = max(result.tiles_real.max(), result.tiles_sim.max())
    for ax, v, lab in ((axes[0], result.tiles_real, labels[0]),
                       (axes[1], result.tiles_sim, labels[1])):
        # [row, col] with row 0 at the top (largest y), as the arena is seen from above
        im = ax.imshow(v.reshape(n, n), vmin=0, vmax=vmax, cmap='viridis')
        ax.set_title(f'{lab}: samples per tile')
        ax.set_xlabel('col')
        ax.set_ylabel('row')
    fig.colorbar(im, ax=axes, shrink=0.8, label='share of samples')
    fig.suptitle(f'Pearson r = {result.r_tiles:.3f}')
    save(fig, 'similarity_tiles')

    fig, axes = plt.subplots(1, 3, figsize=(13, 3.4), layout='constrained')
    for ax, edges, a, b, r, xl in (
            (axes[0], result.time_edges, result.time_real, result.time_sim, result.r_time,
             'time between consecutive samples (s)'),
            (axes[1], result.dist_edges, result.dist_real, result.dist_sim, result.r_dist,
             'distance between consecutive samples (m)'),
            (axes[2], result.wall_edges, result.wall_real, result.wall_sim, result.r_wall,
             'distance of a sample to the nearest wall (m)')):
        ax.stairs(a, edges, label=labels[0], color='k')
        ax.stairs(b, edges, label=labels[1], color='C1')
        ax.set_xlabel(xl)
        ax.set_ylabel('probability per bin')
        ax.set_title(f'Pearson r = {r:.3f}')
        ax.legend(fontsize=8)
    save(fig, 'similarity_gaps')
    return written
