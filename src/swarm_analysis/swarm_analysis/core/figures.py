"""Figures from result files only (STYLE.md 15), matplotlib with the Agg backend, PNG + PDF.

``make_figures(results_dir, out_dir)`` walks ``results_dir`` for ``summary.json`` files and
draws, from the tables next to each (``trials``, ``samples``, ``history`` as .parquet or .csv):

=========================  ==========================================================  ======
summary ``kind``           figure (file stem)                                          axes
=========================  ==========================================================  ======
run / compare              ``<name>_boxes``: decision time and fraction of robots      2
                           correct per strategy
sweep                      ``<name>_boxes``: the same over the values, and the %       3
                           change of mean decision time against u- (eta: u- and u+
                           as references)
optimise (pso / cmaes)     ``<name>_convergence``: C_i of every evaluation, personal   1
                           bests C*_i (PSO), global best C*
optimise                   ``<name>_params``: mean +- std of each parameter over the    5
                           iterations, with P* of the paper
any with samples           ``<name>_heatmap``: share of samples per tile (+ colorbar)  2
=========================  ==========================================================  ======

What every trial figure shows (a reviewer's checklist):

- each trial as a dot (the distribution) beside the mean with its 95 % bootstrap interval
  (``stats.bootstrap_ci``); decision time counts a trial in which some robot never decided as
  T_end (the summaries' convention: the mean is then a lower bound), and such *censored*
  trials are drawn hollow, on a dashed T_end line;
- the % change of the mean decision time against the baseline strategy u- (``none``) with its
  paired 95 % interval: from ``summary.json`` (``change_vs``) when it has it, else computed
  from the trials (``stats.pct_change_ci``, paired by trial index);
- accuracy as the fraction of robots with the correct final decision per trial (``n_correct /
  n_robots``; undecided robots are not correct), which is what the bimodal belief-accuracy
  hides, with the mean belief in the correct answer (``accuracy``) as a hollow diamond;
- a title that says what is shown, legends outside the axes, and a caption line with the
  preset, fill, swarm size, eta, T_end, trials and seed read from the trials table.

``<name>`` is the folder's path below ``results_dir`` with ``/`` replaced by ``_`` (the folder's
own name for ``results_dir`` itself). Each function returns ``FigureRecord(name, paths,
n_axes)``. Layouts are fixed (no constrained layout, no tight bounding box): drawing cost
is one render per file.
"""

from __future__ import annotations

from dataclasses import dataclass
import json
import math
import multiprocessing
from pathlib import Path

import numpy as np
import pandas as pd

from swarm_analysis.core import stats
from swarm_analysis.core.experiments import find_table, read_table

# plain Unicode, not mathtext: parsing mathtext is a large share of the drawing time
STRATEGY_LABEL = {'none': 'u\u207b', 'positive': 'u\u207a', 'soft': 'u\u02e2'}
STRATEGY_COLOR = {'none': 'C0', 'positive': 'C1', 'soft': 'C2'}
BASELINE = 'none'
OPTIMIZER_LABEL = {'pso': 'PSO', 'cmaes': 'CMA-ES'}
PARAM_LABEL = {'gamma0_ms': '\u03b3\u2080 (ms)', 'gamma_ms': '\u03b3 (ms)',
               'tau_ms': '\u03c4 (ms)', 'theta_c_mm': '\u03b8_c (mm)',
               'theta_o': '\u03b8_o'}
SWEEP_LABEL = {'eta': '\u03b7', 'fill': 'fill ratio f', 'loss': 'message loss',
               'robots': 'robots', 'difficulty': "target Moran's I",
               'faulty': 'faulty robots k', 'track': 'tracking time constant (s, 0 = off)'}
N_BOOT = 2000          # bootstrap resamples of the figures' intervals
CAPTION_SIZE = 7.5
DPI = 150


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
        fig.savefig(p, dpi=DPI)
        paths.append(p)
    n = len(fig.axes)
    plt.close(fig)
    return FigureRecord(name, paths, n)


# what a trial table says ----------------------------------------------------------------------

def _col(trials: pd.DataFrame, name: str, default=math.nan) -> np.ndarray:
    if name in trials.columns:
        return trials[name].to_numpy(dtype=float)
    return np.full(len(trials), default, dtype=float)


def trial_outcomes(trials: pd.DataFrame) -> pd.DataFrame:
    """Per trial: ``decision_time`` (s, T_end if censored), ``censored`` (some robot undecided
    at T_end), ``frac_correct`` (robots with the correct final decision / robots) and
    ``belief_accuracy`` (the ``accuracy`` column); faulty robots (``n_faulty``) do not count."""
    dt = _col(trials, 'decision_time')
    t_end = _col(trials, 't_end')
    if 'all_decided' in trials.columns:
        censored = ~trials['all_decided'].to_numpy(dtype=bool)
    else:
        censored = np.isfinite(t_end) & (dt >= t_end - 1e-9)
    n_rob = _col(trials, 'n_robots')
    if not np.isfinite(n_rob).all():
        n_rob = _col(trials, 'robots')
    if 'n_correct' in trials.columns and np.isfinite(n_rob).all():
        frac = _col(trials, 'n_correct') / (n_rob - _col(trials, 'n_faulty', 0.0))
    else:
        frac = _col(trials, 'accuracy')
    return pd.DataFrame({'decision_time': dt, 'censored': censored, 'frac_correct': frac,
                         'belief_accuracy': _col(trials, 'accuracy'),
                         'strategy': trials['strategy'].to_numpy(),
                         'trial': _col(trials, 'trial', 0.0).astype(int),
                         'value': _col(trials, 'value')})


def _one(trials: pd.DataFrame, name: str, fmt: str = '{:g}') -> str | None:
    if name not in trials.columns:
        return None
    vals = pd.unique(trials[name].dropna())
    if len(vals) == 0:
        return None
    if len(vals) == 1:
        v = vals[0]
        return fmt.format(v) if isinstance(v, (int, float, np.number)) else str(v)
    return 'varies'


def caption(trials: pd.DataFrame, extra: str = '') -> str:
    """One line: setting, trials per group, seed (from the table's own columns)."""
    parts = []
    p = _one(trials, 'preset')
    if p:
        parts.append(f'{p} preset')
    f = _one(trials, 'fill_nominal') or _one(trials, 'fill')
    if f and f != 'varies':
        parts.append(f'f = {f}')
    r = _one(trials, 'robots') or _one(trials, 'n_robots')
    if r and r != 'varies':
        parts.append(f'{r} robots')
    if 'strategy' in trials.columns and 'eta' in trials.columns and \
            (trials['strategy'] == 'soft').any():
        e = _one(trials[trials['strategy'] == 'soft'], 'eta')
        if e and e != 'varies':
            parts.append(f'\u03b7 = {e}')
    loss = _one(trials, 'loss')
    if loss and loss not in ('0', 'varies'):
        parts.append(f'loss {loss}')
    parts += _beyond_paper(trials)
    t = _one(trials, 't_end')
    if t:
        parts.append(f'T_end = {t} s')
    keys = [k for k in ('strategy', 'value') if k in trials.columns
            and trials[k].notna().any()]
    sizes = trials.groupby(keys, dropna=False).size() if keys else pd.Series([len(trials)])
    n = f'{sizes.min()}' if sizes.min() == sizes.max() else f'{sizes.min()}-{sizes.max()}'
    parts.append(f'{n} trials per {"strategy" if keys == ["strategy"] else "group"}')
    s = _one(trials, 'seed', '{:d}')
    if s:
        parts.append(f'seed {s}')
    text = ', '.join(parts)
    return f'{text}. {extra}' if extra else text


def _beyond_paper(trials: pd.DataFrame) -> list:
    """Caption parts of the studies beyond the paper (docs/studies.md) that are not off."""
    parts = []
    b = _one(trials, 'burst_s')
    if b and b != '0':
        parts.append(f'loss in bursts of {b} s')
    rng = _one(trials, 'range_m')
    if rng and rng not in ('inf', 'varies'):
        parts.append(f'radio range {rng} m')
    a = _one(trials, 'arena_m', '{:.3g}')
    if a and a != '1':
        parts.append('arena grows with the swarm' if a == 'varies' else f'arena {a} m')
    k = _one(trials, 'n_faulty')
    if k and k != '0':
        parts.append(f'fault {_one(trials, "fault")}')
    z = _one(trials, 'screen_z')
    if z and z != '0':
        parts.append(f'screen z = {z}')
    fa = _one(trials, 'fill_after')
    if fa and fa != 'nan':
        parts.append(f'f -> {fa} at {_one(trials, "t_change_s")} s')
    return parts


def _caption_at(fig, y: float, text: str) -> None:
    """The caption line(s) centred at height ``y``, wrapped to the figure's width."""
    import textwrap
    width_chars = int(fig.get_figwidth() * 15)
    fig.text(0.5, y, textwrap.fill(text, width_chars), ha='center', va='center',
             fontsize=CAPTION_SIZE, color='0.25')


def _offsets(n: int, width: float) -> np.ndarray:
    """Deterministic spread of n dots over ``width`` (golden-ratio sequence)."""
    return ((np.arange(n) * 0.6180339887) % 1.0 - 0.5) * width


def _mean_ci(x, rng) -> tuple:
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return math.nan, (math.nan, math.nan)
    if x.size < 2:
        return float(x.mean()), (math.nan, math.nan)
    return float(x.mean()), stats.bootstrap_ci(x, rng, n_boot=N_BOOT)


def _dots(ax, x0, values, censored, color, width=0.22, size=14):
    values = np.asarray(values, dtype=float)
    censored = np.asarray(censored, dtype=bool)
    xs = x0 + _offsets(len(values), width)
    ok = ~censored
    ax.scatter(xs[ok], values[ok], s=size, color=color, alpha=0.55, lw=0, zorder=2)
    if censored.any():
        ax.scatter(xs[censored], values[censored], s=size * 2.2, facecolors='none',
                   edgecolors=color, marker='^', lw=0.8, zorder=2)


def _mean_bar(ax, x, mean, ci, color='k', marker='D'):
    if not math.isfinite(mean):
        return
    lo, hi = ci
    yerr = None if not (math.isfinite(lo) and math.isfinite(hi)) else \
        [[mean - lo], [hi - mean]]
    ax.errorbar([x], [mean], yerr=yerr, fmt=marker, color=color, mfc=color, ms=5,
                capsize=4, lw=1.4, zorder=3)


def _legend_handles(plt, with_belief=True, t_end=True):
    from matplotlib.lines import Line2D
    h = [Line2D([], [], ls='none', marker='o', color='0.4', alpha=0.6, ms=4, label='one trial'),
         Line2D([], [], ls='none', marker='^', mfc='none', color='0.4', ms=6,
                label='censored: no decision by T_end (counted as T_end)'),
         Line2D([], [], marker='D', color='k', ms=5, label='mean, 95 % CI')]
    if with_belief:
        h.append(Line2D([], [], ls='none', marker='d', mfc='none', color='k', ms=6,
                        label='mean belief in the correct answer'))
    if t_end:
        h.append(Line2D([], [], ls='--', color='0.5', lw=0.8, label='T_end'))
    return h


def _time_axis(ax, o: pd.DataFrame, t_end: float | None) -> None:
    """Decision-time axis from 0: up to T_end (dashed) when a trial is censored, else to
    just above the slowest trial."""
    top = float(np.nanmax(o['decision_time'])) if len(o) else 1.0
    if t_end and o['censored'].any():
        ax.axhline(t_end, ls='--', color='0.5', lw=0.8, zorder=1)
        top = t_end
    ax.set_ylim(0, max(top, 1e-9) * 1.06)


def _change(doc: dict, s: str, base: str, trials_s, trials_b, rng) -> dict | None:
    """% change of mean decision time of ``s`` against ``base`` (summary's, else computed)."""
    ch = (doc.get(s) or {}).get('change_vs', {}).get(base, {}).get('decision_time') \
        if isinstance(doc.get(s), dict) else None
    if ch and ch.get('pct') is not None:
        return ch
    a = trials_b.set_index('trial')['decision_time']
    b = trials_s.set_index('trial')['decision_time']
    common = a.index.intersection(b.index)
    if len(common) < 2:
        return None
    return stats.pct_change_ci(a.loc[common].to_numpy(), b.loc[common].to_numpy(), rng,
                               n_boot=N_BOOT)


def _fmt_change(ch: dict | None) -> str:
    if not ch or ch.get('pct') is None or not math.isfinite(ch['pct']):
        return ''
    lo, hi = ch.get('pct_ci', [math.nan, math.nan])
    ci = f'\n[{lo:+.1f}, {hi:+.1f}]' if lo is not None and math.isfinite(lo) else ''
    return f'\n{ch["pct"]:+.1f} %{ci}'


# the figures ----------------------------------------------------------------------------------

def plot_strategy_boxes(trials: pd.DataFrame, out: Path, name: str, title: str = '',
                        doc: dict | None = None, seed: int = 0) -> FigureRecord:
    """Decision time and fraction of robots correct per strategy (dots, mean, 95 % CI)."""
    plt = _plt()
    doc = doc or {}
    o = trial_outcomes(trials)
    strategies = [s for s in STRATEGY_LABEL if s in set(o['strategy'])]
    base = BASELINE if BASELINE in strategies else strategies[0]
    t_end = _col(trials, 't_end')
    t_end = float(np.nanmax(t_end)) if np.isfinite(t_end).any() else None
    fig, axes = plt.subplots(1, 2, figsize=(9, 4.8))
    fig.subplots_adjust(left=0.08, right=0.98, top=0.82, bottom=0.34, wspace=0.28)
    rng = stats.stat_rng(seed, 17)
    labels = []
    for k, s in enumerate(strategies):
        sel = o[o['strategy'] == s]
        c = STRATEGY_COLOR[s]
        _dots(axes[0], k - 0.12, sel['decision_time'], sel['censored'], c)
        _mean_bar(axes[0], k + 0.2, *_mean_ci(sel['decision_time'], rng))
        _dots(axes[1], k - 0.12, sel['frac_correct'], sel['censored'], c)
        _mean_bar(axes[1], k + 0.2, *_mean_ci(sel['frac_correct'], rng))
        mb = np.nanmean(sel['belief_accuracy']) if len(sel) else math.nan
        if math.isfinite(mb):
            axes[1].plot([k + 0.34], [mb], marker='d', mfc='none', color='k', ms=7, zorder=3)
        if s == base:
            labels.append(STRATEGY_LABEL[s] + '\nbaseline')
        else:
            labels.append(STRATEGY_LABEL[s] + _fmt_change(
                _change(doc, s, base, sel, o[o['strategy'] == base], rng)))
    axes[0].set_ylabel('decision time (s)')
    axes[0].set_title('decision time of the swarm (last robot decided)', fontsize=9)
    _time_axis(axes[0], o, t_end)
    axes[1].set_ylabel('fraction of robots correct')
    axes[1].set_ylim(-0.05, 1.05)
    axes[1].set_title('accuracy: robots with the correct final decision', fontsize=9)
    for ax in axes:
        ax.set_xticks(range(len(strategies)))
        ax.set_xlim(-0.6, len(strategies) - 0.4)
        ax.grid(axis='y', lw=0.3, alpha=0.5)
    axes[0].set_xticklabels(labels, fontsize=8)
    axes[1].set_xticklabels([STRATEGY_LABEL[s] for s in strategies])
    others = ', '.join(STRATEGY_LABEL[s] for s in strategies if s != base)
    fig.text(0.08, 0.035, f'% under {others}: change of mean decision time against '
             f'{STRATEGY_LABEL[base]}, paired bootstrap 95 % CI', fontsize=CAPTION_SIZE)
    handles = _legend_handles(plt, t_end=bool(t_end) and bool(o['censored'].any()))
    fig.legend(handles=handles, loc='lower center', bbox_to_anchor=(0.5, 0.08), ncol=3,
               fontsize=7.5, frameon=False)
    fig.suptitle(title or 'Decision time and accuracy by information-sharing strategy',
                 fontsize=11)
    _caption_at(fig, 0.905, caption(trials))
    return _save(fig, out, name)


def plot_sweep_boxes(trials: pd.DataFrame, param: str, out: Path, name: str,
                     title: str = '', seed: int = 0) -> FigureRecord:
    """Decision time, fraction correct and % change vs u- over the sweep's values.

    Rows with value NaN (the eta sweep's u- and u+ references) are drawn as horizontal
    reference lines with their 95 % band; every other value is one group of dots per strategy.
    """
    plt = _plt()
    o = trial_outcomes(trials)
    vals = o['value'].to_numpy(dtype=float)
    finite = sorted(set(vals[np.isfinite(vals)].tolist()))
    strategies = [s for s in STRATEGY_LABEL if s in set(o['strategy'])]
    width = 0.7 / max(1, len(strategies))
    t_end = _col(trials, 't_end')
    t_end = float(np.nanmax(t_end)) if np.isfinite(t_end).any() else None
    rng = stats.stat_rng(seed, 19)
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.4))
    fig.subplots_adjust(left=0.06, right=0.99, top=0.8, bottom=0.27, wspace=0.3)
    refs = o[np.isnan(vals)]
    for s in [s for s in strategies if (refs['strategy'] == s).any()]:
        sel = refs[refs['strategy'] == s]
        for ax, col in ((axes[0], 'decision_time'), (axes[1], 'frac_correct')):
            m, (lo, hi) = _mean_ci(sel[col], rng)
            ax.axhline(m, color=STRATEGY_COLOR[s], lw=1.2, ls='-.', zorder=1)
            if math.isfinite(lo):
                ax.axhspan(lo, hi, color=STRATEGY_COLOR[s], alpha=0.12, lw=0, zorder=0)
    for si, s in enumerate(strategies):
        # one scatter / errorbar call per strategy and panel (artists are the drawing cost)
        dots = {0: ([], [], []), 1: ([], [], [])}        # x, y, censored
        bars = {0: ([], [], [], []), 1: ([], [], [], [])}  # x, mean, minus, plus
        pct, pct_lo, pct_hi, pxs = [], [], [], []
        for gi, g in enumerate(finite):
            sel = o[(o['strategy'] == s) & (vals == g)]
            if not len(sel):
                continue
            x = gi + (si - (len(strategies) - 1) / 2) * width
            for k, col in enumerate(('decision_time', 'frac_correct')):
                v = sel[col].to_numpy(dtype=float)
                dots[k][0].extend(x - width * 0.22 + _offsets(len(v), width * 0.35))
                dots[k][1].extend(v)
                dots[k][2].extend(sel['censored'].to_numpy(dtype=bool))
                m, (lo, hi) = _mean_ci(v, rng)
                if math.isfinite(m):
                    bars[k][0].append(x + width * 0.18)
                    bars[k][1].append(m)
                    bars[k][2].append(m - lo if math.isfinite(lo) else 0.0)
                    bars[k][3].append(hi - m if math.isfinite(hi) else 0.0)
            base = o[(o['strategy'] == BASELINE) & (vals == g)]
            if not len(base):
                base = refs[refs['strategy'] == BASELINE]
            if s != BASELINE and len(base):
                ch = _change({}, s, BASELINE, sel, base, rng)
                if ch and math.isfinite(ch['pct']):
                    pxs.append(x + width * 0.18)
                    pct.append(ch['pct'])
                    lo, hi = ch['pct_ci']
                    pct_lo.append(ch['pct'] - lo if math.isfinite(lo) else 0.0)
                    pct_hi.append(hi - ch['pct'] if math.isfinite(hi) else 0.0)
        c = STRATEGY_COLOR[s]
        for k in (0, 1):
            dx, dy, dc = (np.asarray(a) for a in dots[k])
            if dx.size:
                dc = dc.astype(bool)
                axes[k].scatter(dx[~dc], dy[~dc], s=8, color=c, alpha=0.55, lw=0, zorder=2)
                if dc.any():
                    axes[k].scatter(dx[dc], dy[dc], s=18, facecolors='none', edgecolors=c,
                                    marker='^', lw=0.8, zorder=2)
            bx, bm, bl, bh = bars[k]
            if bx:
                axes[k].errorbar(bx, bm, yerr=[bl, bh], fmt='D-' if k == 0 else 'D', ms=5,
                                 capsize=4, color=c, lw=1.2, zorder=3)
        if pxs:
            axes[2].errorbar(pxs, pct, yerr=[pct_lo, pct_hi], fmt='D', ms=4, capsize=3,
                             color=c, lw=1.2)
    axes[2].axhline(0.0, color='k', lw=0.6)
    _time_axis(axes[0], o, t_end)
    axes[1].set_ylim(-0.05, 1.05)
    axes[0].set_ylabel('decision time (s)')
    axes[1].set_ylabel('fraction of robots correct')
    axes[2].set_ylabel(f'change of mean decision time vs {STRATEGY_LABEL[BASELINE]} (%)')
    axes[0].set_title('decision time', fontsize=9)
    axes[1].set_title('accuracy: robots with the correct final decision', fontsize=9)
    axes[2].set_title(f'% change against {STRATEGY_LABEL[BASELINE]}, paired 95 % CI',
                      fontsize=9)
    for ax in axes:
        ax.set_xticks(range(len(finite)))
        ax.set_xticklabels([f'{g:g}' for g in finite])
        ax.set_xlim(-0.6, len(finite) - 0.4)
        ax.set_xlabel(SWEEP_LABEL.get(param, param))
        ax.grid(axis='y', lw=0.3, alpha=0.5)
    from matplotlib.lines import Line2D
    handles = [Line2D([], [], marker='o', ls='none', color=STRATEGY_COLOR[s], ms=5,
                      label=STRATEGY_LABEL[s]) for s in strategies]
    if len(refs):
        handles.append(Line2D([], [], ls='-.', color='0.3',
                              label='reference (independent of the value): mean, 95 % band'))
    handles += _legend_handles(plt, with_belief=False,
                               t_end=bool(t_end) and bool(o['censored'].any()))
    for h in handles:
        if h.get_label() == 'mean, 95 % CI':
            h.set_label('mean, 95 % CI (strategy colour)')
    fig.legend(handles=handles, loc='lower center', bbox_to_anchor=(0.5, 0.0), ncol=4,
               fontsize=7.5, frameon=False)
    what = SWEEP_LABEL.get(param, param)
    fig.suptitle(title or f'Decision time and accuracy over {what}', fontsize=11)
    _caption_at(fig, 0.9, caption(trials))
    return _save(fig, out, name)


def _optimiser_caption(doc: dict) -> str:
    st = doc.get('setting') or {}
    op = doc.get('optimizer_params') or {}
    parts = []
    if st:
        strat = STRATEGY_LABEL.get(st.get('strategy'), st.get('strategy', '?'))
        parts.append(f'{st.get("preset", "?")} preset, strategy {strat}, '
                     f'f = {st.get("fill", "?")}, {st.get("robots", "?")} robots, '
                     f'T_end = {st.get("t_end", "?"):g} s'
                     if isinstance(st.get('t_end'), (int, float)) else
                     f'{st.get("preset", "?")} preset')
    if op:
        who = (f'{op["particles"]} particles' if 'particles' in op else
               f'population {op.get("popsize", "?")}')
        parts.append(f'{who} x {op.get("evals", "?")} evaluations, '
                     f'{op.get("iterations", "?")} iterations')
    if 'trials' in doc:
        parts.append(f'{doc["trials"]} trials')
    if 'seed' in doc:
        parts.append(f'seed {doc["seed"]}')
    return ', '.join(parts)


def plot_convergence(history: pd.DataFrame, out: Path, name: str, title: str = '',
                     doc: dict | None = None) -> FigureRecord:
    """C_i of every evaluation, personal bests (when the optimiser has them), global best."""
    plt = _plt()
    doc = doc or {}
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    fig.subplots_adjust(left=0.11, right=0.98, top=0.84, bottom=0.27)
    it = history['iteration'].to_numpy()
    ax.scatter(it, history['cost'], s=8, c='0.55', lw=0, label='C\u1d62 of one evaluation')
    pb = history['pbest_cost'].to_numpy(dtype=float) if 'pbest_cost' in history else \
        np.full(len(history), np.nan)
    if np.isfinite(pb).any():
        for _, g in history.groupby('particle'):
            ax.plot(g['iteration'], g['pbest_cost'], color='C0', lw=0.5, alpha=0.4)
        mean_pb = history.groupby('iteration')['pbest_cost'].mean()
        ax.plot(mean_pb.index, mean_pb.to_numpy(), color='C0', lw=1.5,
                label='personal bests C*\u1d62 (thin: each; bold: mean)')
    gb = history.groupby('iteration')['gbest_cost'].first()
    ax.step(gb.index, gb.to_numpy(), where='post', color='k', lw=2,
            label='global best C*')
    from matplotlib.ticker import MaxNLocator
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel('iteration')
    ax.set_ylabel('cost (lower is better)')
    ax.grid(lw=0.3, alpha=0.5)
    fig.legend(loc='lower center', bbox_to_anchor=(0.5, 0.0), ncol=2, fontsize=7.5,
               frameon=False)
    opt_name = OPTIMIZER_LABEL.get(doc.get('optimizer'), 'optimiser')
    fig.suptitle(title or f'{opt_name}: cost of every evaluation and the best so far',
                 fontsize=11)
    _caption_at(fig, 0.9, _optimiser_caption(doc))
    return _save(fig, out, name)


def plot_param_progress(history: pd.DataFrame, names, out: Path, name: str,
                        reference: dict | None = None, title: str = '',
                        doc: dict | None = None) -> FigureRecord:
    """Mean +- std over the particles of each parameter, per iteration (one axes each)."""
    plt = _plt()
    names = [n for n in names if n in history.columns]
    fig, axes = plt.subplots(1, len(names), figsize=(2.7 * len(names), 3.4), squeeze=False)
    fig.subplots_adjust(left=0.06, right=0.99, top=0.78, bottom=0.3, wspace=0.45)
    g = history.groupby('iteration')
    for ax, n in zip(axes[0], names):
        m = g[n].mean()
        s = g[n].std(ddof=0)
        ax.plot(m.index, m.to_numpy(), color='C0', label='mean over the particles (population)')
        ax.fill_between(m.index, (m - s).to_numpy(), (m + s).to_numpy(), color='C0',
                        alpha=0.25, lw=0, label='+- 1 std')
        if reference and n in reference:
            ax.axhline(reference[n], color='k', ls='--', lw=1, label="the paper's P*")
        from matplotlib.ticker import MaxNLocator
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_xlabel('iteration')
        ax.set_ylabel(PARAM_LABEL.get(n, n))
        ax.grid(lw=0.3, alpha=0.5)
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc='lower center', bbox_to_anchor=(0.5, 0.0), ncol=3,
               fontsize=7.5, frameon=False)
    opt_name = OPTIMIZER_LABEL.get((doc or {}).get('optimizer'), 'optimiser')
    fig.suptitle(title or f'{opt_name}: the parameters over the iterations', fontsize=11)
    _caption_at(fig, 0.86, _optimiser_caption(doc or {}))
    return _save(fig, out, name)


def plot_heatmap(samples: pd.DataFrame, out: Path, name: str, tiles: int = 5,
                 title: str = '', note: str = '') -> FigureRecord:
    """Share of samples per tile, % (world.txt orientation: row 0 at the top)."""
    plt = _plt()
    counts = np.zeros((tiles, tiles))
    np.add.at(counts, (samples['row'].to_numpy(dtype=int), samples['col'].to_numpy(dtype=int)),
              1.0)
    pct = 100.0 * counts / max(1.0, counts.sum())
    fig, ax = plt.subplots(figsize=(5.0, 4.6))
    fig.subplots_adjust(left=0.12, right=0.92, top=0.83, bottom=0.12)
    im = ax.imshow(pct, cmap='viridis', origin='upper', vmin=0.0)
    for r in range(tiles):
        for c in range(tiles):
            ax.text(c, r, f'{pct[r, c]:.1f}', ha='center', va='center', fontsize=7,
                    color='w' if pct[r, c] < pct.max() * 0.6 else 'k')
    ax.set_xticks(range(tiles))
    ax.set_yticks(range(tiles))
    ax.set_xlabel('tile column (x)')
    ax.set_ylabel('tile row (row 0 at the largest y)')
    fig.colorbar(im, ax=ax, label='share of samples (%)', fraction=0.046, pad=0.04)
    n_trials = samples.groupby(['strategy', 'trial']).ngroups if \
        {'strategy', 'trial'} <= set(samples.columns) else None
    fig.suptitle(title or 'Where the robots sampled: share of own samples per tile (%)',
                 fontsize=10)
    cap = f'{int(counts.sum())} samples' + (f' of {n_trials} trials' if n_trials else '')
    _caption_at(fig, 0.9, cap + (f'; {note}' if note else ''))
    return _save(fig, out, name)


def figures_for(folder: Path, out: Path, name: str) -> list:
    """Every figure the results in ``folder`` (one summary.json) allow."""
    doc = json.loads((folder / 'summary.json').read_text())
    kind = doc.get('kind')
    seed = int(doc.get('seed', 0) or 0)
    made = []
    trials_p = find_table(folder, 'trials')
    trials = read_table(trials_p) if trials_p is not None else None
    if kind in ('run', 'compare') and trials is not None:
        made.append(plot_strategy_boxes(trials, out, f'{name}_boxes', doc=doc, seed=seed))
    if kind == 'sweep' and trials is not None:
        made.append(plot_sweep_boxes(trials, doc.get('param', ''), out, f'{name}_boxes',
                                     seed=seed))
    hist_p = find_table(folder, 'history')
    if kind == 'optimise' and hist_p is not None:
        hist = read_table(hist_p)
        made.append(plot_convergence(hist, out, f'{name}_convergence', doc=doc))
        made.append(plot_param_progress(hist, doc.get('space', {}).get('names', []), out,
                                        f'{name}_params', doc.get('paper_p_star'), doc=doc))
    samples_p = find_table(folder, 'samples')
    if samples_p is not None:
        s = read_table(samples_p)
        if len(s):
            note = caption(trials) if trials is not None else ''
            made.append(plot_heatmap(s, out, f'{name}_heatmap', note=note))
    return made


def montage(pngs, out: str | Path, columns: int = 2, tile_px: int = 900) -> Path:
    """One PNG of ``pngs`` in a grid, ``columns`` wide, each scaled to ``tile_px`` wide."""
    from PIL import Image

    if not pngs:
        raise ValueError('montage: no figures to put together')
    if columns < 1 or tile_px < 50:
        raise ValueError(f'columns={columns}, tile_px={tile_px}: need columns >= 1 and '
                         'tile_px >= 50')
    tiles = []
    for p in pngs:
        with Image.open(p) as im:
            im = im.convert('RGB')
            h = max(1, round(im.height * tile_px / im.width))
            tiles.append(im.resize((tile_px, h), Image.LANCZOS))
    rows = [tiles[i:i + columns] for i in range(0, len(tiles), columns)]
    heights = [max(t.height for t in row) for row in rows]
    sheet = Image.new('RGB', (columns * tile_px, sum(heights)), 'white')
    y = 0
    for row, h in zip(rows, heights):
        for k, t in enumerate(row):
            sheet.paste(t, (k * tile_px, y))
        y += h
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    sheet.quantize(256).save(out, optimize=True)   # figures have few colours: 256 suffice
    return out


def make_figures(results_dir: str | Path, out_dir: str | Path, progress=None,
                 workers: int = 1) -> list:
    """Figures of every result folder below ``results_dir`` (module doc), in folder order;
    ``progress(n)`` after each folder. With ``workers`` > 1 the folders are drawn in that many
    forked processes (where fork exists)."""
    root = Path(results_dir)
    if not root.is_dir():
        raise FileNotFoundError(f'--results {str(root)!r} is not a folder')
    if int(workers) < 1:
        raise ValueError(f'workers={workers} is out of range: must be >= 1')
    out = Path(out_dir)
    jobs = []
    for summary in sorted(root.rglob('summary.json')):
        folder = summary.parent
        rel = folder.relative_to(root)
        name = '_'.join(rel.parts) if rel.parts else (root.resolve().name or 'results')
        jobs.append((folder, out, name))
    made = []
    if int(workers) > 1 and len(jobs) > 1 and 'fork' in multiprocessing.get_all_start_methods():
        from concurrent.futures import ProcessPoolExecutor
        _plt()   # imported once, before the fork
        ctx = multiprocessing.get_context('fork')
        with ProcessPoolExecutor(min(int(workers), len(jobs)), mp_context=ctx) as pool:
            for fut in [pool.submit(figures_for, *job) for job in jobs]:
                made.extend(fut.result())
                if progress is not None:
                    progress(1)
        return made
    for job in jobs:
        made.extend(figures_for(*job))
        if progress is not None:
            progress(1)
    return made
