"""``swarm-analysis compare``: u-, u+ and u^s on the same seeds, with bootstrap intervals.

Example::

    swarm-analysis compare --fill 0.48 --trials 100 --seed 1 --json --out out/compare

Every strategy runs trials 0..N-1 of ``--seed`` (same patterns, start poses, motor offsets and
random streams). The JSON is keyed by strategy name (``none``, ``positive``, ``soft``): each
entry is the ``run`` summary plus ``change_vs`` every other strategy X: the change of mean
decision time and of mean accuracy from X to this strategy, ``pct`` = 100 (mean - mean_X) /
mean_X with ``pct_ci`` and ``diff`` with ``diff_ci``, 95 % paired percentile bootstrap
(10000 resamples of the trials). The paper's headline is ``soft.change_vs.positive`` (-20.52 %
decision time, -0.78 % accuracy) and ``soft.change_vs.none`` (-22.10 %, -1.22 %).
"""

from __future__ import annotations

import argparse
import sys
import time

from swarm_analysis.commands.run import (
    add_output_args,
    add_setting_args,
    check_trials,
    emit,
    executor_from_args,
    fmt_summary,
    progress_bar,
    setting_from_args,
)
from swarm_analysis.core import experiments as ex
from swarm_robot.core.params import STRATEGIES


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register the sub-command."""
    p = subparsers.add_parser(
        'compare', help='the three strategies on the same seeds, %% changes with 95 %% CIs',
        description='Run u-, u+ and u^s on the same randomized trials and compare decision '
                    'time and accuracy with paired bootstrap intervals (docs/experiments.md).')
    add_setting_args(p, strategy=False)
    p.add_argument('--strategies', nargs='+', choices=STRATEGIES, default=list(STRATEGIES),
                   help='strategies to compare (default: none positive soft)')
    p.add_argument('--samples', action='store_true',
                   help='also record every observation (samples.<fmt>)')
    add_output_args(p)
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Run the comparison; 0 on success."""
    check_trials(args.trials)
    strategies = list(dict.fromkeys(args.strategies))
    settings = [setting_from_args(args, strategy=s, label=s) for s in strategies]
    wall0 = time.perf_counter()
    total = args.trials * len(settings)
    with executor_from_args(args) as exe, progress_bar(args, total, 'compare') as update:
        res = ex.run_experiment(settings, args.seed, range(args.trials), exe, update,
                                log_samples=args.samples)
    doc = {'command': 'compare', 'kind': 'compare'}
    doc.update(ex.compare_doc(settings, res, args.seed))
    params = ex.flat_params(settings[0])
    params.pop('strategy')
    doc.update({'strategies': strategies, 'trials': args.trials, 'seed': args.seed,
                'setting': {k: v for k, v in settings[0].to_dict().items()
                            if k not in ('strategy', 'label')},
                'parameters': params, 'code_version': ex.code_version()})
    doc['wall_s'] = time.perf_counter() - wall0
    if args.out:
        ex.write_results(args.out, {
            'trials': [r for rows in res.trials for r in rows],
            'robots': [r for rows in res.robots for r in rows],
            'samples': [r for rows in res.samples for r in rows]}, doc, args.format)
        print(f'wrote {args.out}/summary.json and records ({args.format})', file=sys.stderr)
    lines = [fmt_summary(s, doc[s]) for s in strategies]
    for s in strategies:
        for o, ch in doc[s]['change_vs'].items():
            if strategies.index(o) < strategies.index(s):
                d, a = ch['decision_time'], ch['accuracy']
                lines.append(f'{s} vs {o}: decision time {d["pct"]:+.2f} % '
                             f'[{d["pct_ci"][0]:+.2f}, {d["pct_ci"][1]:+.2f}], accuracy '
                             f'{a["pct"]:+.2f} % [{a["pct_ci"][0]:+.2f}, {a["pct_ci"][1]:+.2f}]')
    emit(doc, args, '\n'.join(lines))
    return 0
