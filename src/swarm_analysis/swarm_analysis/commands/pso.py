"""``swarm-analysis pso``: optimise the walk and decision parameters (PSO or CMA-ES).

Example (the paper's run: u-, f = 0.48, 30 particles x 16 evaluations x 50 iterations)::

    swarm-analysis pso --out out/pso --json
    swarm-analysis pso --variant rugbotsim --preset rugbotsim --out out/pso-rugbotsim
    swarm-analysis pso --optimizer cmaes --out out/cmaes      # same budget, CMA-ES
    swarm-analysis pso --out out/pso --resume                 # go on from the checkpoint

Searches gamma0, gamma, tau, theta_c, theta_o (``swarm_analysis.core.pso``: weights, bounds,
P0, cost mean + 1.1 std of the trial costs, bounds by clipping, theta_o rounded). Each
iteration's particles x evaluations go to the executor in one submission. ``--out DIR`` gets
checkpoint.pkl after every iteration (``--resume`` continues from it, bit for bit),
evals/iter_NNNNN.<fmt>, and at the end history.<fmt>, evaluations.<fmt>, best_params.yaml
(P*, a flat robot config for ``--params``) and summary.json. The same seed gives the same
``--json`` output apart from ``wall_s``.
"""

from __future__ import annotations

import argparse

from swarm_analysis.commands.run import (
    add_output_args,
    add_setting_args,
    emit,
    executor_from_args,
    progress_bar,
    setting_from_args,
)
from swarm_analysis.core import pso
from swarm_robot.core.params import STRATEGIES


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register the sub-command."""
    p = subparsers.add_parser(
        'pso', help='optimise gamma0, gamma, tau, theta_c, theta_o (noise-resistant PSO)',
        description="The paper's noise-resistant PSO (or the authors' variant, or CMA-ES on "
                    'the same budget) over the walk and decision parameters '
                    '(docs/experiments.md).')
    p.add_argument('--optimizer', choices=pso.OPTIMIZERS, default='pso',
                   help='pso (default) or cmaes (library CMA-ES, same budget)')
    p.add_argument('--variant', choices=pso.VARIANTS, default=None,
                   help="paper or rugbotsim PSO: budget, weights, bounds (default: the "
                        "preset's name)")
    p.add_argument('--iterations', type=int, default=None, help='iterations (paper: 50)')
    p.add_argument('--particles', type=int, default=None, help='particles (paper: 30)')
    p.add_argument('--evals', type=int, default=None,
                   help='evaluations per particle per iteration (paper: 16)')
    p.add_argument('--extra-evals', type=int, default=None,
                   help='extra evaluations of the best share (rugbotsim: 10)')
    p.add_argument('--resume', action='store_true',
                   help='continue from the checkpoint in --out')
    p.add_argument('--strategy', choices=STRATEGIES, default=None,
                   help="strategy the parameters are tuned for (default: the --params file's "
                        'if it sets one, else none = u-, as in the paper)')
    add_setting_args(p, strategy=False, trials=None)
    add_output_args(p)
    p.set_defaults(func=run)
    return p


def pso_params(args: argparse.Namespace, variant: str) -> pso.PSOParams:
    """The variant's PSOParams with the budget options applied."""
    import dataclasses
    base = pso.PSO_VARIANTS[variant]
    change = {k: v for k, v in (('iterations', args.iterations), ('particles', args.particles),
                                ('evals', args.evals), ('extra_evals', args.extra_evals))
              if v is not None}
    return dataclasses.replace(base, **change)


def run(args: argparse.Namespace) -> int:
    """Run the optimisation; 0 on success."""
    if args.resume and not args.out:
        raise ValueError('--resume needs --out DIR (the folder with checkpoint.pkl)')
    variant = args.variant or args.preset
    params = pso_params(args, variant)
    setting = setting_from_args(args, default_strategy='none', label=f'{args.optimizer}')
    budget = params.iterations * params.trials_per_iteration
    with executor_from_args(args) as exe, progress_bar(args, budget, args.optimizer) as update:
        doc = pso.optimise(setting, args.optimizer, variant, params, args.seed, args.out,
                           args.resume, exe, args.format, update, doc_extra={'command': 'pso'})
    best = doc['best']
    text = (f'{args.optimizer} ({variant}): best cost {best["cost"]:.4f} at iteration '
            f'{best["iteration"]}: ' + ', '.join(f'{k} = {v:g}' for k, v in
                                                  best['params'].items()))
    emit(doc, args, text)
    return 0
