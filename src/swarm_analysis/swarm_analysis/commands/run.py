"""``swarm-analysis run``: one setting, N randomized trials, summary and tidy records.

Example::

    swarm-analysis run --strategy soft --eta 1000 --fill 0.48 --trials 100 --seed 1 --json \\
        --out out/run-soft

Runs trials 0..N-1 of ``--seed`` on the batch engine (``swarm_analysis.core.experiments``) and
prints the summary: ``decision_time`` {mean, median, std, p90, n, mean_ci95} (s; T_end for
trials some robot never decided), ``accuracy`` {mean, median, std, mean_ci95},
``undecided_fraction`` (trials not fully decided), ``correct_fraction`` (robots with the right
final decision), the setting, every robot parameter, the seed and the code version; ``wall_s``
is the only field that changes between two runs with the same options. Without ``--params``
the walk and decision parameters are the preset's (P* of PAPER.md for ``paper``).
``--out DIR`` writes summary.json, trials.<fmt> (one row per trial), robots.<fmt> (one row per
robot) and, with ``--samples``, samples.<fmt> (one row per observation).

This module also holds the options and helpers the other experiment commands share.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import time

from swarm_analysis.commands.progress import progress
from swarm_analysis.core import experiments as ex
from swarm_analysis.core import stats
from swarm_analysis.core.executors import EXECUTORS, make_executor
from swarm_analysis.node_params import T_END
from swarm_robot.core.params import (
    cli_help,
    cli_type,
    DROP_PROB,
    DT,
    load_flat,
    N_ROBOTS,
    param_specs,
    ParamSpec,
    PRESETS,
    SEED,
    STRATEGIES,
)
from swarm_sim.core.sensors import SENSOR_MODELS
from swarm_sim.core.world import WorldConfig

# shared options and helpers ------------------------------------------------------------------


def spec_option(p: argparse.ArgumentParser, flag: str, name: str, spec: ParamSpec, default,
                shown: str | None = None) -> None:
    """An option that sets the quantity ``name``: parsed and checked with its one spec, its
    help text the spec's (description, what is allowed, the default)."""
    p.add_argument(flag, type=cli_type(name, spec), default=default,
                   help=cli_help(spec._replace(default=default), shown))


def add_setting_args(p: argparse.ArgumentParser, strategy: bool = True,
                     trials: int | None = 100, fill: bool = True) -> None:
    """Options that describe a setting (strategy, eta, fill, robots, preset, params, ...)."""
    specs = param_specs()
    if strategy:
        p.add_argument('--strategy', choices=STRATEGIES, default=None,
                       help="none = u-, positive = u+, soft = u^s (default: the --params "
                            "file's strategy if it sets one, else soft)")
    spec_option(p, '--eta', 'eta', specs['eta'], None, "the preset's, 1000 for paper")
    if fill:
        spec_option(p, '--fill', 'fill', WorldConfig.SPECS['fill'], 0.48)
    if trials is not None:
        p.add_argument('--trials', type=int, default=trials,
                       help=f'randomized trials per setting (default {trials})')
    spec_option(p, '--seed', 'seed', SEED, 1)
    spec_option(p, '--robots', 'n_robots', N_ROBOTS, 5)
    p.add_argument('--preset', choices=PRESETS, default='paper',
                   help='robot and world preset (default paper)')
    p.add_argument('--params', metavar='FILE.yaml', default=None,
                   help='flat robot parameters on top of the preset (e.g. the best_params.yaml '
                        'of swarm-analysis pso)')
    spec_option(p, '--dt', 'dt', DT, 0.05)
    spec_option(p, '--t-end', 't_end', T_END, 1200.0)
    spec_option(p, '--loss', 'drop_prob', DROP_PROB, 0.0)
    p.add_argument('--sensor', choices=sorted(SENSOR_MODELS), default=None,
                   help="sensor model (default: the preset's: ideal for paper, gamma for "
                        'rugbotsim)')


def add_output_args(p: argparse.ArgumentParser) -> None:
    """--json, --out, --format, --executor, --address, --workers, --no-progress."""
    p.add_argument('--json', action='store_true', help='print the summary as JSON on stdout')
    p.add_argument('--out', metavar='DIR', default=None,
                   help='write summary.json and the tidy records into DIR')
    p.add_argument('--format', choices=ex.FORMATS, default='parquet',
                   help='record file format (default parquet)')
    p.add_argument('--executor', choices=[k for k in EXECUTORS if k != 'inline'],
                   default='local', help='local process pool (default) or a Ray cluster')
    p.add_argument('--address', default='auto',
                   help='Ray address: auto, HOST:PORT, or local (default auto)')
    p.add_argument('--workers', type=int, default=None,
                   help='local worker processes (default: os.cpu_count())')
    p.add_argument('--no-progress', action='store_true', help='no progress bar on stderr')


def check_trials(n: int) -> None:
    """--trials must be >= 1."""
    if n < 1:
        raise ValueError(f'--trials {n} is out of range: must be >= 1')


def params_file_strategy(path: str | None) -> str | None:
    """The ``strategy`` a flat --params file sets, or None (no file, or no such key)."""
    value = load_flat(path).get('strategy') if path else None
    return None if value is None else str(value)


def setting_from_args(args: argparse.Namespace, default_strategy: str = 'soft',
                      **change) -> ex.Setting:
    """The ``Setting`` the options describe (``change`` overrides fields). The strategy is
    --strategy if given, else the --params file's, else ``default_strategy``: a file's
    strategy is never replaced by a default the user did not type."""
    strategy = (getattr(args, 'strategy', None) or params_file_strategy(args.params)
                or default_strategy)
    kw = dict(strategy=strategy, eta=args.eta,
              fill=getattr(args, 'fill', 0.48), robots=args.robots, loss=args.loss,
              sensor=args.sensor, dt=args.dt, t_end=args.t_end, preset=args.preset,
              params_file=args.params)
    kw.update(change)
    return ex.Setting(**kw)


@contextlib.contextmanager
def executor_from_args(args: argparse.Namespace):
    """The executor the options ask for, closed afterwards."""
    ex_ = make_executor(args.executor, args.address, args.workers)
    try:
        yield ex_
    finally:
        ex_.close()


def progress_bar(args: argparse.Namespace, total: int, desc: str, unit: str = 'trial'):
    """Progress on stderr (``commands.progress``: a bar on a terminal, plain lines in a log;
    off with --no-progress); yields ``update(n)``."""
    return progress(desc, total, unit, disable=args.no_progress)


def emit(doc: dict, args: argparse.Namespace, text: str) -> None:
    """``--json``: the document on stdout; else a short text."""
    if args.json:
        sys.stdout.write(ex.json_text(doc) + '\n')
    else:
        print(text)


def fmt_summary(name: str, s: dict) -> str:
    """One line: mean / median decision time, accuracy, undecided and correct shares."""
    d, a = s['decision_time'], s['accuracy']
    return (f'{name:<26} T_d mean {d["mean"]:7.1f} s  median {d["median"]:7.1f} s  '
            f'p90 {d["p90"]:7.1f} s  accuracy {a["mean"]:.4f}  undecided '
            f'{s["undecided_fraction"]:.3f}  correct {s["correct_fraction"]:.3f}')


# the command ---------------------------------------------------------------------------------


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register the sub-command."""
    p = subparsers.add_parser(
        'run', help='run one setting N times: decision time, accuracy, records',
        description='Run N randomized trials of one setting on the batch engine and summarise '
                    'them (docs/experiments.md).')
    add_setting_args(p)
    p.add_argument('--samples', action='store_true',
                   help='also record every observation (samples.<fmt>, for the heat map)')
    add_output_args(p)
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Run the setting; 0 on success."""
    check_trials(args.trials)
    setting = setting_from_args(args)
    wall0 = time.perf_counter()
    with executor_from_args(args) as exe, progress_bar(args, args.trials, 'run') as update:
        res = ex.run_experiment([setting], args.seed, range(args.trials), exe, update,
                                log_samples=args.samples)
    rows = res.trials[0]
    summary = ex.summarize(rows, stats.stat_rng(args.seed, 0))
    doc = {'command': 'run', 'kind': 'run'}
    doc.update(summary)
    doc.update({'seed': args.seed, 'setting': setting.to_dict(),
                'parameters': ex.flat_params(setting), 'code_version': ex.code_version()})
    doc['wall_s'] = time.perf_counter() - wall0
    if args.out:
        ex.write_results(args.out, {'trials': rows, 'robots': res.robots[0],
                                    'samples': res.samples[0]}, doc, args.format)
        print(f'wrote {args.out}/summary.json and records ({args.format})', file=sys.stderr)
    emit(doc, args, fmt_summary(setting.label, summary))
    return 0
