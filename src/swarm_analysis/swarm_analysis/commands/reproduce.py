"""``swarm-analysis reproduce``: the paper's pipeline end to end, results, figures, report.md.

Examples::

    swarm-analysis reproduce --out out/reproduce                     # the paper's budget
    swarm-analysis reproduce --budget small --out out/mini          # miniature, seconds
    swarm-analysis reproduce --trials 100 --pso-iterations 5 --presets paper --out out/r5

Per preset (``--presets``, default both): PSO for u- (the preset's PSO variant) -> our P*;
CMA-ES on the same budget (``--no-cmaes`` to skip); a validation of every candidate
parameter set on the same fresh trials; the eta search over five values, the fill sweep at
f in {0.44, 0.48, 0.52, 0.56} and the three strategies at f = 0.48, ``--trials`` randomized
simulations per setting with shared pattern seeds, using our P* (``--params-from pso``,
default) or the preset's parameters (``--params-from preset``). Then figures and report.md
(our numbers beside the paper's, with 95 % bootstrap intervals) in ``--out``, and timing.json
(where the time goes). ``--budget small`` (or the ``--pso-*`` / ``--trials`` overrides) runs a
miniature. ``--resume`` continues the optimisations from their checkpoints.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
import shlex
import sys

from swarm_analysis.commands.progress import progress
from swarm_analysis.commands.run import executor_from_args, spec_option
from swarm_analysis.core import experiments as ex
from swarm_analysis.core.executors import EXECUTORS
from swarm_analysis.core.report import BUDGETS, run_pipeline
from swarm_analysis.node_params import T_END
from swarm_robot.core.params import DT, PRESETS, SEED


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register the sub-command."""
    p = subparsers.add_parser(
        'reproduce', help="the paper's pipeline end to end: PSO, eta search, fill sweep, report",
        description="Run the paper's pipeline (PSO for u-, eta search, fill sweep) for each "
                    'preset and write results, figures and report.md (docs/reproduce.md).')
    p.add_argument('--out', required=True, metavar='DIR', help='folder for everything')
    p.add_argument('--budget', choices=list(BUDGETS), default='full',
                   help="full = the paper's (default); small = a miniature for tests / CI")
    p.add_argument('--trials', type=int, default=None,
                   help='randomized trials per setting (full: 100)')
    p.add_argument('--validation-trials', type=int, default=None,
                   help='fresh trials per candidate parameter set (full: 100)')
    p.add_argument('--pso-iterations', type=int, default=None, help='PSO iterations')
    p.add_argument('--pso-particles', type=int, default=None, help='PSO particles')
    p.add_argument('--pso-evals', type=int, default=None, help='evaluations per particle')
    p.add_argument('--pso-extra-evals', type=int, default=None,
                   help='extra evaluations of the best share (rugbotsim variant)')
    spec_option(p, '--t-end', 't_end', T_END, None, 'full: 1200')
    spec_option(p, '--dt', 'dt', DT, None, 'full: 0.05')
    p.add_argument('--presets', nargs='+', choices=PRESETS, default=list(PRESETS),
                   help='presets to run (default: paper rugbotsim)')
    p.add_argument('--params-from', choices=('pso', 'preset'), default='pso',
                   help='walk/decision parameters of the experiments: our PSO result '
                        "(default) or the preset's")
    p.add_argument('--no-cmaes', action='store_true', help='skip the CMA-ES comparison')
    spec_option(p, '--seed', 'seed', SEED, 1)
    p.add_argument('--resume', action='store_true',
                   help='continue the optimisations from their checkpoints')
    p.add_argument('--format', choices=ex.FORMATS, default='parquet',
                   help='record file format (default parquet)')
    p.add_argument('--executor', choices=[k for k in EXECUTORS if k != 'inline'],
                   default='local', help='local process pool (default) or a Ray cluster')
    p.add_argument('--address', default='auto', help='Ray address (default auto)')
    p.add_argument('--workers', type=int, default=None,
                   help='local worker processes (default: os.cpu_count())')
    p.add_argument('--json', action='store_true', help='print timing.json on stdout')
    p.add_argument('--no-progress', action='store_true', help='no progress bars on stderr')
    p.set_defaults(func=run)
    return p


def budget_from_args(args: argparse.Namespace):
    """The named budget with the command-line overrides."""
    b = BUDGETS[args.budget]
    change = {k: getattr(args, k) for k in ('trials', 'validation_trials', 'pso_iterations',
                                            'pso_particles', 'pso_evals', 'pso_extra_evals',
                                            't_end', 'dt') if getattr(args, k) is not None}
    return replace(b, **change)


def command_line(args: argparse.Namespace) -> str:
    """The canonical command line of these options (for the report)."""
    parts = ['swarm-analysis', 'reproduce', '--budget', args.budget]
    for k in ('trials', 'validation_trials', 'pso_iterations', 'pso_particles', 'pso_evals',
              'pso_extra_evals', 't_end', 'dt'):
        v = getattr(args, k)
        if v is not None:
            parts += [f'--{k.replace("_", "-")}', f'{v:g}' if isinstance(v, float) else str(v)]
    parts += ['--presets', *args.presets, '--params-from', args.params_from,
              '--seed', str(args.seed)]
    if args.no_cmaes:
        parts.append('--no-cmaes')
    if args.executor != 'local':
        parts += ['--executor', args.executor, '--address', args.address]
    parts += ['--out', args.out]
    return ' '.join(shlex.quote(p) for p in parts)


def run(args: argparse.Namespace) -> int:
    """Run the pipeline; 0 on success."""
    budget = budget_from_args(args)

    def bars(desc, total, unit='trial'):
        return progress(f'reproduce {desc}', total, unit, disable=args.no_progress)

    with executor_from_args(args) as exe:
        doc = run_pipeline(args.out, args.presets, budget, args.seed, exe, args.params_from,
                           not args.no_cmaes, args.resume, args.format, bars,
                           command_line(args))
    if args.json:
        sys.stdout.write(ex.json_text(doc) + '\n')
    else:
        print(f'wrote {args.out}/report.md ({doc["wall_s"]:.1f} s; timing in '
              f'{args.out}/timing.json)')
    return 0
