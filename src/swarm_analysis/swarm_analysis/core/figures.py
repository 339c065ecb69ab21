"""Figures from result files only (STYLE.md 15), matplotlib with the Agg backend, PNG + PDF.

``make_figures(results_dir, out_dir)`` walks ``results_dir`` for ``summary.json`` files and
draws, from the tables next to each (``trials``, ``samples``, ``history`` as .parquet or .csv):

=========================  ==========================================================  ======
summary ``kind``           figure (file stem)                                          axes
=========================  ==========================================================  ======
run / compare              ``<name>_boxes``: decision time and accuracy per strategy   2
sweep                      ``<name>_boxes``: decision time and accuracy over the       2
                           values, one box per strategy (eta: u- and u+ as references)
optimise (pso / cmaes)     ``<name>_convergence``: C_i of every particle, personal     1
                           bests C*_i (PSO), global best C*
optimise                   ``<name>_params``: mean +- std of each parameter over the    5
                           iterations, with P* of the paper
any with samples           ``<name>_heatmap``: share of samples per tile (+ colorbar)  2
=========================  ==========================================================  ======

``<name>`` is the folder's path below ``results_dir`` with ``/`` replaced by ``_`` (the folder's
own name for ``results_dir`` itself). Each function returns ``FigureRecord(name, paths,
n_axes)``.
"""

from __future__ import annotations

from dataclasses import dataclass
import json
import math
from pathlib import Path

import numpy as np
import pandas as pd

from swarm_analysis.core.experiments import find_table, read_table

STRATEGY_LABEL = {'none': '$u^-$', 'positive': '$u^+$', 'soft': '$u^s$'}
STRATEGY_COLOR = {'none': 'C0', 'positive': 'C1', 'soft': 'C2'}
PARAM_LABEL = {'gamma0_ms': r'$\gamma_0$ (ms)', 'gamma_ms': r'$\gamma$ (ms)',
               'tau_ms': r'$\tau$ (ms)', 'theta_c_mm': r'$\theta_c$ (mm)',
               'theta_o': r'$\theta_o$'}
SWEEP_LABEL = {'eta': r'$\eta$', 'fill': 'fill ratio $f$', 'loss': 'message loss',
               'robots': 'robots', 'difficulty': "target Moran's I"}


@dataclass
class FigureRecord:
    """A written figure: its name, files (PNG, PDF) and number of axes."""

    name: str
    paths: list
    n_axes: int


def _plt():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def _save(fig, out: Path, name: str) -> FigureRecord:
    plt = _plt()
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for ext in ('png', 'pdf'):
        p = out / f'{name}.{ext}'
        fig.savefig(p, dpi=150, bbox_inches='tight')
        paths.append(p)
    n = len(fig.axes)
    plt.close(fig)
    return FigureRecord(name, paths, n)


def _box(ax, data, positions, color, width):
    data = [np.asarray(d, dtype=float)[np.isfinite(np.asarray(d, dtype=float))] for d in data]
    bp = ax.boxplot(data, positions=positions, widths=width, patch_artist=True,
                    manage_ticks=False, showfliers=True,
                    flierprops={'markersize': 2, 'alpha': 0.5})
    for b in bp['boxes']:
        b.set_facecolor(color)
        b.set_alpha(0.6)
    for m in bp['medians']:
        m.set_color('k')
    return bp


def plot_strategy_boxes(trials: pd.DataFrame, out: Path, name: str,
                        title: str = '') -> FigureRecord:
    """Decision time and accuracy per strategy (one box each)."""
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(8, 3.4), layout='constrained')
    strategies = [s for s in STRATEGY_LABEL if s in set(trials['strategy'])]
    for ax, col, ylab in ((axes[0], 'decision_time', 'decision time (s)'),
                          (axes[1], 'accuracy', 'accuracy')):
        for k, s in enumerate(strategies):
            _box(ax, [trials.loc[trials['strategy'] == s, col]], [k], STRATEGY_COLOR[s], 0.6)
        ax.set_xticks(range(len(strategies)))
        ax.set_xticklabels([STRATEGY_LABEL[s] for s in strategies])
        ax.set_ylabel(ylab)
        ax.set_xlabel('strategy')
    if title:
        fig.suptitle(title, fontsize=10)
    return _save(fig, out, name)


def plot_sweep_boxes(trials: pd.DataFrame, param: str, out: Path, name: str,
                     title: str = '') -> FigureRecord:
    """Decision time and accuracy over the sweep's values, one box per strategy per value.

    Rows with value NaN (the eta sweep's u- and u+ references) form the first group.
    """
    plt = _plt()
    vals = trials['value'].to_numpy(dtype=float)
    finite = sorted(set(vals[np.isfinite(vals)].tolist()))
    groups = ([math.nan] if np.isnan(vals).any() else []) + finite
    strategies = [s for s in STRATEGY_LABEL if s in set(trials['strategy'])]
    width = 0.8 / max(1, len(strategies))
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6), layout='constrained')
    for ax, col, ylab in ((axes[0], 'decision_time', 'decision time (s)'),
                          (axes[1], 'accuracy', 'accuracy')):
        for si, s in enumerate(strategies):
            data, pos = [], []
            for gi, g in enumerate(groups):
                sel = (trials['strategy'] == s) & (np.isnan(vals) if math.isnan(g)
                                                   else vals == g)
                if sel.any():
                    data.append(trials.loc[sel, col])
                    pos.append(gi + (si - (len(strategies) - 1) / 2) * width)
            if data:
                _box(ax, data, pos, STRATEGY_COLOR[s], width * 0.9)
        ax.set_xticks(range(len(groups)))
        ax.set_xticklabels(['ref.' if math.isnan(g) else f'{g:g}' for g in groups])
        ax.set_xlabel(SWEEP_LABEL.get(param, param))
        ax.set_ylabel(ylab)
    handles = [plt.Rectangle((0, 0), 1, 1, color=STRATEGY_COLOR[s], alpha=0.6)
               for s in strategies]
    axes[1].legend(handles, [STRATEGY_LABEL[s] for s in strategies], fontsize=8)
    if title:
        fig.suptitle(title, fontsize=10)
    return _save(fig, out, name)


def plot_convergence(history: pd.DataFrame, out: Path, name: str,
                     title: str = '') -> FigureRecord:
    """C_i of every particle, personal bests (when the optimiser has them), global best."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 3.6), layout='constrained')
    it = history['iteration'].to_numpy()
    ax.scatter(it, history['cost'], s=6, c='0.6', lw=0, label=r'$C_i$')
    pb = history['pbest_cost'].to_numpy(dtype=float)
    if np.isfinite(pb).any():
        for _, g in history.groupby('particle'):
            ax.plot(g['iteration'], g['pbest_cost'], color='C0', lw=0.5, alpha=0.4)
        mean_pb = history.groupby('iteration')['pbest_cost'].mean()
        ax.plot(mean_pb.index, mean_pb.to_numpy(), color='C0', lw=1.5,
                label=r'$C^*_i$ (each; mean bold)')
    gb = history.groupby('iteration')['gbest_cost'].first()
    ax.step(gb.index, gb.to_numpy(), where='post', color='k', lw=2, label=r'$C^*$')
    ax.set_xlabel('iteration')
    ax.set_ylabel('cost')
    ax.legend(fontsize=8)
    if title:
        ax.set_title(title, fontsize=10)
    return _save(fig, out, name)


def plot_param_progress(history: pd.DataFrame, names, out: Path, name: str,
                        reference: dict | None = None, title: str = '') -> FigureRecord:
    """Mean +- std over the particles of each parameter, per iteration (one axes each)."""
    plt = _plt()
    names = [n for n in names if n in history.columns]
    fig, axes = plt.subplots(1, len(names), figsize=(2.6 * len(names), 2.8),
                             layout='constrained', squeeze=False)
    g = history.groupby('iteration')
    for ax, n in zip(axes[0], names):
        m = g[n].mean()
        s = g[n].std(ddof=0)
        ax.plot(m.index, m.to_numpy(), color='C0')
        ax.fill_between(m.index, (m - s).to_numpy(), (m + s).to_numpy(), color='C0',
                        alpha=0.25, lw=0)
        if reference and n in reference:
            ax.axhline(reference[n], color='k', ls='--', lw=1, label='paper P*')
        ax.set_xlabel('iteration')
        ax.set_ylabel(PARAM_LABEL.get(n, n))
    if reference:
        axes[0][0].legend(fontsize=7)
    if title:
        fig.suptitle(title, fontsize=10)
    return _save(fig, out, name)


def plot_heatmap(samples: pd.DataFrame, out: Path, name: str, tiles: int = 5,
                 title: str = '') -> FigureRecord:
    """Share of samples per tile (world.txt orientation: row 0 at the top)."""
    plt = _plt()
    counts = np.zeros((tiles, tiles))
    np.add.at(counts, (samples['row'].to_numpy(dtype=int), samples['col'].to_numpy(dtype=int)),
              1.0)
    share = counts / max(1.0, counts.sum())
    fig, ax = plt.subplots(figsize=(4.4, 3.8), layout='constrained')
    im = ax.imshow(share, cmap='viridis', origin='upper')
    for r in range(tiles):
        for c in range(tiles):
            ax.text(c, r, f'{100 * share[r, c]:.1f}', ha='center', va='center', fontsize=7,
                    color='w' if share[r, c] < share.max() * 0.6 else 'k')
    ax.set_xticks(range(tiles))
    ax.set_yticks(range(tiles))
    ax.set_xlabel('tile column')
    ax.set_ylabel('tile row')
    fig.colorbar(im, ax=ax, label='share of samples')
    ax.set_title(title or f'samples per tile (n = {int(counts.sum())}, %)', fontsize=10)
    return _save(fig, out, name)


def figures_for(folder: Path, out: Path, name: str) -> list:
    """Every figure the results in ``folder`` (one summary.json) allow."""
    doc = json.loads((folder / 'summary.json').read_text())
    kind = doc.get('kind')
    made = []
    trials_p = find_table(folder, 'trials')
    if kind in ('run', 'compare') and trials_p is not None:
        made.append(plot_strategy_boxes(read_table(trials_p), out, f'{name}_boxes', name))
    if kind == 'sweep' and trials_p is not None:
        made.append(plot_sweep_boxes(read_table(trials_p), doc.get('param', ''), out,
                                     f'{name}_boxes', name))
    hist_p = find_table(folder, 'history')
    if kind == 'optimise' and hist_p is not None:
        hist = read_table(hist_p)
        made.append(plot_convergence(hist, out, f'{name}_convergence',
                                     f'{name} ({doc.get("optimizer", "")})'))
        made.append(plot_param_progress(hist, doc.get('space', {}).get('names', []), out,
                                        f'{name}_params', doc.get('paper_p_star'), name))
    samples_p = find_table(folder, 'samples')
    if samples_p is not None:
        s = read_table(samples_p)
        if len(s):
            made.append(plot_heatmap(s, out, f'{name}_heatmap'))
    return made


def make_figures(results_dir: str | Path, out_dir: str | Path) -> list:
    """Figures of every result folder below ``results_dir`` (module doc)."""
    root = Path(results_dir)
    if not root.is_dir():
        raise FileNotFoundError(f'--results {str(root)!r} is not a folder')
    out = Path(out_dir)
    made = []
    for summary in sorted(root.rglob('summary.json')):
        folder = summary.parent
        rel = folder.relative_to(root)
        name = '_'.join(rel.parts) if rel.parts else (root.resolve().name or 'results')
        made.extend(figures_for(folder, out, name))
    return made
