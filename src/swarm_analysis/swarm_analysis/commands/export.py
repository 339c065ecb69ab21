"""``swarm-analysis export``: trials in the real swarm's CSV or the authors' trial folders.

Examples::

    swarm-analysis export --simulate --world data/real-calibration/world.txt \\
        --physical out/physical.yaml --trials 3 --format real-csv --out out/export
    swarm-analysis export --from BAG_FOLDER --format webots --world world.txt --out out/wb

Sources: ``--from`` any sample source ``load_records`` reads (a recorded bag folder, a record
file, a real CSV, an authors' trial folder; repeat), or ``--simulate``: a batch run with sample
logging of the calibration set-up (the options of ``swarm-analysis similarity --simulate``).
``--format real-csv`` writes ``<out>/<run>.csv`` per run, ``--format webots`` writes
``<out>/Instance_<i>/`` (``world.txt`` from ``--world``, ``webots_log_<i>.txt``) per run;
both formats are described in ``swarm_analysis.core.export`` and read back by
``load_records`` (so ``similarity`` and ``calibrate-threshold`` take them).
"""

from __future__ import annotations

import argparse
from pathlib import Path
import re
import sys

import yaml

from swarm_analysis.commands.run import spec_option
from swarm_analysis.commands.similarity import simulated_params
from swarm_analysis.core.export import write_real_csv, write_webots_folder
from swarm_analysis.core.realdata import concat, load_records, read_world
from swarm_analysis.core.similarity import simulate_samples
from swarm_analysis.node_params import T_END
from swarm_robot.core.params import SEED


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register the sub-command."""
    p = subparsers.add_parser(
        'export', help="write trials as the real swarm's CSV or the authors' trial folders",
        description="Write sample records (batch run, bag, record file) in the real swarm's "
                    "CSV format or as the authors' per-trial log folders.")
    p.add_argument('--from', dest='sources', action='append', default=[], metavar='PATH',
                   help='a sample source (bag folder, record file, CSV, trial folder); repeat')
    p.add_argument('--simulate', action='store_true',
                   help='export a batch run of the calibration set-up')
    p.add_argument('--world', help='world.txt (pattern simulated; written into webots folders)')
    p.add_argument('--physical', metavar='YAML', help='physical-robot model (fit-physical)')
    p.add_argument('--params', metavar='YAML', help='robot parameter file (flat names)')
    p.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                   help='override a robot parameter of the simulated runs; repeat')
    p.add_argument('--trials', type=int, default=3, help='simulated trials (3)')
    spec_option(p, '--seed', 'seed', SEED, 0)
    spec_option(p, '--t-end', 't_end', T_END, 1200.0)
    p.add_argument('--sensor', default='accelerometer', help='sensor model of the simulation')
    p.add_argument('--format', choices=('real-csv', 'webots'), required=True)
    p.add_argument('--out', required=True, metavar='DIR', help='output folder')
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Export; 0 on success."""
    parts = [load_records(p) for p in args.sources]
    if args.simulate:
        if not args.world:
            raise ValueError('--simulate needs --world (the pattern of the simulated arena)')
        physical = yaml.safe_load(Path(args.physical).read_text()) if args.physical else {}
        params = simulated_params(physical, args.params, args.set)
        parts.append(simulate_samples(params, args.seed, args.trials, args.t_end, args.world,
                                      args.sensor, physical=physical))
    if not parts:
        raise ValueError('nothing to export: give --from PATH or --simulate')
    if args.format == 'webots' and not args.world:
        raise ValueError('--format webots needs --world (the folder holds the pattern)')
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for i, (name, rec) in enumerate(concat(parts).runs()):
        if args.format == 'real-csv':
            written.append(write_real_csv(rec, out / f'{re.sub(r"[^A-Za-z0-9_.-]", "_", name)}'
                                                     '.csv'))
        else:
            written.append(write_webots_folder(rec, read_world(args.world), out /
                                               f'Instance_{i}', i))
    for w in written:
        print(w, file=sys.stderr)
    return 0
