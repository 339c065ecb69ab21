"""The tables of docs/studies.md, from a sweep's result folder (its ``trials`` table).

``study_table(trials, ref_value)`` gives, per strategy and swept value, the mean decision time
with its 95 % bootstrap interval, the paired change of the mean against the same strategy at
``ref_value`` (same trials: the paired bootstrap of ``stats.pct_change_ci``), the fraction of
robots with the correct final decision (faulty robots excluded), the share of censored trials
(some honest robot undecided at T_end, or on a changing surface: the new correct decision not
held by all at T_end) and, when the folder has several (seed, trial) pairs, their count.

``python -m swarm_analysis.core.studies DIR [--ref VALUE]`` prints the markdown table.
"""

from __future__ import annotations

import argparse
import math
import sys

import numpy as np
import pandas as pd

from swarm_analysis.core import stats
from swarm_analysis.core.experiments import find_table, read_table

STRATEGY_ORDER = ('none', 'positive', 'soft')


def _ci(x, rng) -> tuple[float, float, float]:
    x = np.asarray(x, dtype=float)
    lo, hi = stats.bootstrap_ci(x, rng)
    return float(x.mean()), float(lo), float(hi)


def study_table(trials: pd.DataFrame, ref_value: float | None = None, seed: int = 0) -> list:
    """One dict per (strategy, value); see the module doc. ``ref_value`` None: no change."""
    rows = []
    n_faulty = trials['n_faulty'] if 'n_faulty' in trials.columns else 0
    trials = trials.assign(_frac=trials['n_correct'] / (trials['n_robots'] - n_faulty))
    values = sorted(set(trials['value'].astype(float)))
    for si, s in enumerate(s for s in STRATEGY_ORDER if s in set(trials['strategy'])):
        ref = None
        if ref_value is not None:
            ref = trials[(trials['strategy'] == s) & np.isclose(trials['value'], ref_value)]
            ref = ref.sort_values(['seed', 'trial'])
        for vi, v in enumerate(values):
            sel = trials[(trials['strategy'] == s) & np.isclose(trials['value'], v)]
            if not len(sel):
                continue
            sel = sel.sort_values(['seed', 'trial'])
            rng = stats.stat_rng(seed, 31, si, vi)
            m, lo, hi = _ci(sel['decision_time'], rng)
            f, flo, fhi = _ci(sel['_frac'], rng)
            row = {'strategy': s, 'value': v, 'trials': len(sel), 'decision_time': m,
                   'decision_time_ci': (lo, hi), 'frac_correct': f,
                   'frac_correct_ci': (flo, fhi),
                   'censored': float(np.mean(~sel['all_decided'].to_numpy(dtype=bool)))}
            if ref is not None and len(ref) == len(sel) and not np.isclose(v, ref_value):
                if (ref[['seed', 'trial']].to_numpy() != sel[['seed', 'trial']].to_numpy()).any():
                    raise ValueError('the reference and the value did not run the same trials')
                ch = stats.pct_change_ci(ref['decision_time'], sel['decision_time'], rng)
                row['change_s'] = ch['diff']
                row['change_ci'] = tuple(ch['diff_ci'])
            rows.append(row)
    return rows


def markdown(rows: list, value_name: str = 'value', ref_value: float | None = None) -> str:
    """The rows of ``study_table`` as a markdown table."""
    ref = '' if ref_value is None else f' vs {value_name} = {ref_value:g}'
    out = [f'| strategy | {value_name} | trials | mean decision time (s), 95 % CI | paired '
           f'change{ref} (s), 95 % CI | robots correct, 95 % CI | censored |',
           '|---|---:|---:|---:|---:|---:|---:|']
    for r in rows:
        lo, hi = r['decision_time_ci']
        flo, fhi = r['frac_correct_ci']
        ch = '-'
        if 'change_s' in r and math.isfinite(r['change_s']):
            clo, chi = r['change_ci']
            ch = f'{r["change_s"]:+.1f} [{clo:+.1f}, {chi:+.1f}]'
        out.append(f'| {r["strategy"]} | {r["value"]:g} | {r["trials"]} | '
                   f'{r["decision_time"]:.1f} [{lo:.1f}, {hi:.1f}] | {ch} | '
                   f'{r["frac_correct"]:.3f} [{flo:.3f}, {fhi:.3f}] | {r["censored"]:.3f} |')
    return '\n'.join(out)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog='python -m swarm_analysis.core.studies',
                                description='The markdown table of a sweep result folder.')
    p.add_argument('folder')
    p.add_argument('--ref', type=float, default=None,
                   help='the value each strategy is compared with, paired (default: none)')
    p.add_argument('--name', default='value', help='column name of the swept value')
    args = p.parse_args(argv)
    path = find_table(args.folder, 'trials')
    if path is None:
        print(f'no trials table in {args.folder}', file=sys.stderr)
        return 2
    print(markdown(study_table(read_table(path), args.ref), args.name, args.ref))
    return 0


if __name__ == '__main__':
    sys.exit(main())
