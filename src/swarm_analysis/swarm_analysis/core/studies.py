"""The tables of docs/studies.md, from a sweep's result folder (its ``trials`` table).

``study_table(trials, ref_value)`` gives, per strategy and swept value, the mean decision time
with its 95 % bootstrap interval, the paired change of the mean against the same strategy at
``ref_value`` (same trials: the paired bootstrap of ``stats.pct_change_ci``), the fraction of
robots with the correct final decision (faulty robots excluded), the share of censored trials
(some honest robot undecided at T_end, or on a changing surface: the new correct decision not
held by all at T_end) and, when the folder has several (seed, trial) pairs, their count.

``python -m swarm_analysis.core.studies DIR [--ref VALUE | --against DIR2]`` prints the
markdown table (``--against``: changes against the same strategy and value in DIR2).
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


def study_table(trials: pd.DataFrame, ref_value: float | None = None, seed: int = 0,
                against: pd.DataFrame | None = None,
                robots: pd.DataFrame | None = None) -> list:
    """One dict per (strategy, value); see the module doc. ``ref_value`` None: no change;
    ``against``: another sweep's trials, the change is then against the same strategy and
    value there (e.g. bursty against independent loss). ``robots`` (the sweep's robots
    table): adds ``first_decision``, the mean over trials of the earliest first decision of
    any robot (trials where none decided count T_end)."""
    rows = []
    first = None
    if robots is not None:
        r = robots.assign(value=robots['value'].astype(float))
        first = r.groupby(['strategy', 'value', 'seed', 'trial'])['first_decision_time'].min()
    n_faulty = trials['n_faulty'] if 'n_faulty' in trials.columns else 0
    trials = trials.assign(_frac=trials['n_correct'] / (trials['n_robots'] - n_faulty))
    values = sorted(set(trials['value'].astype(float)))
    for si, s in enumerate(s for s in STRATEGY_ORDER if s in set(trials['strategy'])):
        for vi, v in enumerate(values):
            ref = None
            if against is not None:
                ref = against[(against['strategy'] == s) & np.isclose(against['value'], v)]
            elif ref_value is not None and not np.isclose(v, ref_value):
                ref = trials[(trials['strategy'] == s) & np.isclose(trials['value'], ref_value)]
            if ref is not None:
                ref = ref.sort_values(['seed', 'trial'])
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
            if ref is not None and len(ref):
                keys = ['seed', 'trial']
                if len(ref) != len(sel) or (ref[keys].to_numpy() != sel[keys].to_numpy()).any():
                    raise ValueError('the reference and the value did not run the same trials')
                ch = stats.pct_change_ci(ref['decision_time'], sel['decision_time'], rng)
                row['change_s'] = ch['diff']
                row['change_ci'] = tuple(ch['diff_ci'])
            if first is not None:
                t_end = sel['t_end'].to_numpy(dtype=float)
                f = np.array([first.get((s, float(x), a, b), np.nan) for x, a, b in
                              sel[['value', 'seed', 'trial']].itertuples(index=False)])
                row['first_decision'] = float(np.mean(np.where(np.isnan(f), t_end, f)))
            rows.append(row)
    return rows


def markdown(rows: list, value_name: str = 'value', ref_value: float | None = None,
             against: str | None = None) -> str:
    """The rows of ``study_table`` as a markdown table."""
    ref = '' if ref_value is None else f' vs {value_name} = {ref_value:g}'
    if against:
        ref = f' vs {against}'
    out = [f'| strategy | {value_name} | trials | mean decision time (s), 95 % CI | paired '
           f'change{ref} (s), 95 % CI | robots correct, 95 % CI | censored |',
           '|---|---:|---:|---:|---:|---:|---:|']
    if rows and 'first_decision' in rows[0]:
        out[0] += ' first robot decides (s) |'
        out[1] += '---:|'
    for r in rows:
        lo, hi = r['decision_time_ci']
        flo, fhi = r['frac_correct_ci']
        ch = '-'
        if 'change_s' in r and math.isfinite(r['change_s']):
            clo, chi = r['change_ci']
            ch = f'{r["change_s"]:+.1f} [{clo:+.1f}, {chi:+.1f}]'
        out.append(f'| {r["strategy"]} | {r["value"]:g} | {r["trials"]} | '
                   f'{r["decision_time"]:.1f} [{lo:.1f}, {hi:.1f}] | {ch} | '
                   f'{r["frac_correct"]:.3f} [{flo:.3f}, {fhi:.3f}] | {r["censored"]:.3f} |'
                   + (f' {r["first_decision"]:.1f} |' if 'first_decision' in r else ''))
    return '\n'.join(out)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog='python -m swarm_analysis.core.studies',
                                description='The markdown table of a sweep result folder.')
    p.add_argument('folder')
    p.add_argument('--ref', type=float, default=None,
                   help='the value each strategy is compared with, paired (default: none)')
    p.add_argument('--against', metavar='DIR', default=None,
                   help='another sweep folder: changes against the same strategy and value '
                        'there, paired')
    p.add_argument('--name', default='value', help='column name of the swept value')
    p.add_argument('--first', action='store_true',
                   help="add the mean time of a trial's first decision (robots table)")
    args = p.parse_args(argv)
    tables = []
    for folder in (args.folder, args.against):
        if folder is None:
            tables.append(None)
            continue
        path = find_table(folder, 'trials')
        if path is None:
            print(f'no trials table in {folder}', file=sys.stderr)
            return 2
        tables.append(read_table(path))
    robots = None
    if args.first:
        path = find_table(args.folder, 'robots')
        robots = None if path is None else read_table(path)
    rows = study_table(tables[0], args.ref, against=tables[1], robots=robots)
    what = f'the same in {args.against}' if args.against else None
    print(markdown(rows, args.name, args.ref, what))
    return 0


if __name__ == '__main__':
    sys.exit(main())
