"""``swarm-analysis figures``: figures (PNG + PDF) from result folders, never from memory.

Example::

    swarm-analysis figures --results out/reproduce --out out/reproduce/figures

Walks ``--results`` for ``summary.json`` files written by run, compare, sweep, pso and
reproduce and draws what each allows (``swarm_analysis.core.figures``): box plots of decision
time and accuracy per strategy / over eta / over f (or loss, robots, difficulty), PSO
convergence (C_i, personal bests, global best) and parameter mean +- std over the iterations,
and the heat map of samples over the tiles. ``--json`` prints the list of files written.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import sys

from swarm_analysis.commands.progress import progress
from swarm_analysis.core import experiments as ex
from swarm_analysis.core.figures import make_figures, montage


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register the sub-command."""
    p = subparsers.add_parser(
        'figures', help='draw the figures of result folders (PNG + PDF)',
        description='Make box plots, PSO convergence and heat-map figures from the result '
                    'files under --results (docs/experiments.md).')
    p.add_argument('--results', required=True, metavar='DIR', help='folder of results')
    p.add_argument('--out', required=True, metavar='DIR', help='folder for the figures')
    p.add_argument('--json', action='store_true', help='print the files written as JSON')
    p.add_argument('--workers', type=int, default=None,
                   help='processes drawing the figures (default: os.cpu_count())')
    p.add_argument('--no-progress', action='store_true', help='no progress on stderr')
    p.add_argument('--montage', metavar='FILE.png', default=None,
                   help='also put every PNG written into one image (two columns)')
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Draw the figures; 0 on success (2 if there was nothing to draw)."""
    root = Path(args.results)
    n = sum(1 for _ in root.rglob('summary.json')) if root.is_dir() else 0
    workers = args.workers if args.workers is not None else (os.cpu_count() or 1)
    with progress('figures', n, 'folder', disable=args.no_progress) as update:
        made = make_figures(args.results, args.out, update, workers)
    if args.montage and made:
        montage([f.paths[0] for f in made], args.montage)
        print(f'wrote {args.montage}', file=sys.stderr)
    doc = {'command': 'figures', 'figures': [
        {'name': f.name, 'files': [str(p) for p in f.paths], 'axes': f.n_axes} for f in made]}
    if args.json:
        sys.stdout.write(ex.json_text(doc) + '\n')
    else:
        for f in made:
            print(f'{f.name}: ' + ', '.join(str(p) for p in f.paths))
    if not made:
        print(f'swarm-analysis figures: no result files under {args.results}', file=sys.stderr)
        return 2
    return 0
