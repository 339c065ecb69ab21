"""``swarm-analysis sweep``: one parameter over values, every strategy on the same seeds.

Examples::

    swarm-analysis sweep eta --values 100 500 1000 1500 5000 --trials 100 --out out/eta
    swarm-analysis sweep fill --values 0.44 0.48 0.52 0.56 --trials 100 --out out/fill
    swarm-analysis sweep loss --values 0 0.1 0.2 0.3 0.4 0.5 --json
    swarm-analysis sweep robots --values 5 10 20 50 100
    swarm-analysis sweep difficulty --values -0.6 -0.3 0 0.3 0.6
    swarm-analysis sweep loss --values 0 0.1 0.3 --burst-s 10      # bursty loss, same mean
    swarm-analysis sweep faulty --values 0 1 2 --fault fixed1 --screen-z 3
    swarm-analysis sweep track --values 0 50 200 --fill 0.4 --fill-after 0.6 --t-change 600
    swarm-analysis sweep robots --values 5 20 50 --density --range 0.5

The studies beyond the paper (docs/studies.md) are sweeps with these options: ``--burst-s``
(Gilbert-Elliott bursts of that mean length at the same mean loss), ``--range`` (radio range,
m), ``--density`` (the arena grows with the swarm to keep 5 robots per m^2), ``--fault`` and
``--faulty`` (k faulty robots of a kind), ``--screen-z`` (the robots' defence),
``--track-tau`` (tracking mode), ``--fill-after`` / ``--t-change`` (the surface changes).

Parameters (``swarm_analysis.core.experiments.SWEEPS``): ``eta`` (u^s only; u- and u+ run
once as references unless ``--no-baselines``), ``fill`` (f), ``loss`` (message drop
probability, 0-0.5 for 0-50 %), ``robots`` (swarm size), ``difficulty`` (target Moran's I of
the pattern; each trial's pattern is moved to it by tile swaps, docs/experiments.md). Every
setting runs trials 0..N-1 of ``--seed``. The JSON has ``results`` keyed by setting label
(``soft@fill=0.48``, ...), each the ``run`` summary plus ``strategy``, ``value`` and, where
the references exist at the same value, ``change_vs`` (paired bootstrap, as ``compare``).
"""

from __future__ import annotations

import argparse
import math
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
from swarm_sim.core.world import FAULTS


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register the sub-command."""
    p = subparsers.add_parser(
        'sweep', help='sweep eta, fill, loss, robots, pattern difficulty, faulty robots or '
                      'tracking',
        description='Run every strategy over the values of one parameter on the same '
                    'randomized trials (docs/experiments.md).')
    p.add_argument('param', choices=list(ex.SWEEPS),
                   help='; '.join(f'{k}: {v["help"]}' for k, v in ex.SWEEPS.items())
                   .replace('%', '%%'))
    p.add_argument('--values', nargs='+', type=float, default=None,
                   help='values (default: ' + '; '.join(
                       f'{k} {" ".join(f"{v:g}" for v in s["values"])}'
                       for k, s in ex.SWEEPS.items()) + ')')
    p.add_argument('--strategies', nargs='+', choices=STRATEGIES, default=list(STRATEGIES),
                   help='strategies at each value (default all three; eta: soft only)')
    p.add_argument('--no-baselines', action='store_true',
                   help='eta: do not run u- and u+ as references')
    add_setting_args(p, strategy=False)
    add_study_args(p)
    add_output_args(p)
    p.set_defaults(func=run)
    return p


def add_study_args(p: argparse.ArgumentParser) -> None:
    """The options of the studies beyond the paper (docs/studies.md)."""
    g = p.add_argument_group('beyond the paper (batch engine)')
    g.add_argument('--burst-s', type=float, default=0.0, metavar='S',
                   help='loss in Gilbert-Elliott bursts of mean S s at the same mean loss '
                        '(default 0: independent loss)')
    g.add_argument('--range', type=float, default=math.inf, metavar='M', dest='range_m',
                   help='radio range, m (default inf)')
    g.add_argument('--density', action='store_true',
                   help="arena side 1 m x sqrt(robots / 5): the paper's density at any size")
    g.add_argument('--fault', choices=FAULTS, default='stuck0',
                   help='kind of the faulty robots (default stuck0)')
    g.add_argument('--faulty', type=int, default=0, metavar='K',
                   help='faulty robots per trial (default 0; the faulty sweep sets it)')
    g.add_argument('--screen-z', type=float, default=0.0, metavar='Z',
                   help="defence: drop a sender's messages when they disagree with the "
                        "robot's own observations by more than Z standard errors (default 0: "
                        'off)')
    g.add_argument('--track-tau', type=float, default=0.0, metavar='S', dest='track_tau_s',
                   help='tracking mode: evidence time constant, s (default 0: off)')
    g.add_argument('--fill-after', type=float, default=None, metavar='F',
                   help='the surface changes to fill ratio F at --t-change (default: fixed)')
    g.add_argument('--t-change', type=float, default=600.0, metavar='S', dest='t_change_s',
                   help='time of the surface change, s (default 600)')


def study_fields(args: argparse.Namespace) -> dict:
    """The ``Setting`` fields of the study options."""
    if args.burst_s < 0:
        raise ValueError(f'--burst-s {args.burst_s} is out of range: must be >= 0')
    return dict(burst_s=args.burst_s, range_m=args.range_m, density=args.density,
                fault=args.fault, faulty=args.faulty, screen_z=args.screen_z,
                track_tau_s=args.track_tau_s, fill_after=args.fill_after,
                t_change_s=args.t_change_s)


def run(args: argparse.Namespace) -> int:
    """Run the sweep; 0 on success."""
    check_trials(args.trials)
    spec = ex.SWEEPS[args.param]
    values = args.values if args.values is not None else list(spec['values'])
    base = setting_from_args(args, **study_fields(args))
    settings = ex.sweep_settings(args.param, values, base, args.strategies,
                                 baselines=not args.no_baselines)
    wall0 = time.perf_counter()
    total = args.trials * len(settings)
    with executor_from_args(args) as exe, progress_bar(args, total, f'sweep {args.param}') \
            as update:
        res = ex.run_experiment(settings, args.seed, range(args.trials), exe, update)
    doc = {'command': 'sweep', 'kind': 'sweep', 'param': args.param,
           'values': [spec['cast'](v) for v in values],
           'strategies': sorted({s.strategy for s in settings}, key=STRATEGIES.index),
           'results': ex.sweep_doc(settings, res, args.seed), 'trials': args.trials,
           'seed': args.seed,
           'setting': {k: v for k, v in base.to_dict().items()
                       if k not in ('strategy', 'label', 'sweep', 'value')},
           'code_version': ex.code_version()}
    doc['wall_s'] = time.perf_counter() - wall0
    if args.out:
        ex.write_results(args.out, {
            'trials': [r for rows in res.trials for r in rows],
            'robots': [r for rows in res.robots for r in rows]}, doc, args.format)
        print(f'wrote {args.out}/summary.json and records ({args.format})', file=sys.stderr)
    emit(doc, args, '\n'.join(fmt_summary(k, v) for k, v in doc['results'].items()))
    return 0
