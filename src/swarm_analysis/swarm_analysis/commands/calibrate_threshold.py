"""``swarm-analysis calibrate-threshold``: sweep theta_E over recorded vibration samples.

Example (the real calibration runs, from the repository root)::

    swarm-analysis calibrate-threshold \\
        --data data/real-calibration/CAL_1.csv \\
        --data data/real-calibration/CAL_2.csv \\
        --world data/real-calibration/world.txt --json --out out/calibration

Each ``--data`` file is one run: the authors' CSV or our own sample-record file. ``--json``
prints the result (``theta_fp_eq_fn``, ``theta_min_fill_error``, the whole ``sweep``, maps, edge
bands) on stdout; ``--out DIR`` writes calibration.json, sweep.csv and the figures (PNG + PDF);
``--write-params FILE`` writes a robot parameter file ``theta_e: <theta_fp_eq_fn>`` (what
``similarity --params`` and ``export --params`` read). A ``--data`` may also be a bag folder or
an authors' trial folder (``load_records``).
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path
import sys

from swarm_analysis.core.calibration import calibrate, plot_calibration, threshold_grid
from swarm_analysis.core.realdata import concat, json_safe, load_records, read_world


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register the sub-command."""
    p = subparsers.add_parser(
        'calibrate-threshold', help='calibrate theta_E on recorded vibration samples',
        description='Join each energy sample with the tile the robot stood on, sweep theta_E, '
                    'and report FP, FN and |f - f*| per theta_E (docs/calibration.md).')
    p.add_argument('--data', action='append', required=True, metavar='CSV',
                   help='samples of one run (real-swarm CSV or sample-record file); repeat')
    p.add_argument('--world', required=True, help='world.txt: vibrating tiles, "col,row" a line')
    p.add_argument('--json', action='store_true', help='print the result as JSON on stdout')
    p.add_argument('--out', metavar='DIR', help='write calibration.json, sweep.csv, figures')
    p.add_argument('--theta-min', type=float, default=0.5, help='grid start (default 0.5)')
    p.add_argument('--theta-max', type=float, default=3.0, help='grid end (default 3.0)')
    p.add_argument('--theta-step', type=float, default=0.025, help='grid step (default 0.025)')
    p.add_argument('--f-star', type=float, default=None,
                   help="true fill ratio (default: the world's share of vibrating tiles)")
    p.add_argument('--map-theta', type=float, default=None,
                   help='theta_E of the FP/FN maps (default: the FP = FN value)')
    p.add_argument('--write-params', metavar='YAML',
                   help='write "theta_e: <the FP = FN value>" as a robot parameter file')
    p.add_argument('--tiles-per-side', type=int, default=5, help='arena tiles per side (5)')
    p.add_argument('--size-m', type=float, default=1.0, help='arena edge length in m (1.0)')
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Run the calibration; 0 on success."""
    world = read_world(args.world, args.tiles_per_side)
    records = concat([load_records(p, size_m=args.size_m, tiles_per_side=args.tiles_per_side)
                      for p in args.data])
    thetas = threshold_grid(args.theta_min, args.theta_max, args.theta_step)
    result = calibrate(records, world, thetas, f_star=args.f_star, map_theta=args.map_theta)
    doc = json_safe(result.to_dict())
    doc['inputs'] = {'data': [str(p) for p in args.data], 'world': str(args.world),
                     'runs': list(records.run_names),
                     'grid': {'min': args.theta_min, 'max': args.theta_max,
                              'step': args.theta_step}}
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / 'calibration.json').write_text(json.dumps(doc, indent=1, allow_nan=False) + '\n')
        rows = result.sweep.rows()
        with open(out / 'sweep.csv', 'w', newline='') as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
        figs = plot_calibration(result, records, world, out)
        print(f'wrote {out / "calibration.json"}, {out / "sweep.csv"} and {len(figs)} figure '
              f'files to {out}', file=sys.stderr)
    if args.write_params:
        pp = Path(args.write_params)
        pp.parent.mkdir(parents=True, exist_ok=True)
        pp.write_text('# theta_E calibrated by swarm-analysis calibrate-threshold (FP = FN) on '
                      + ', '.join(str(Path(p).name) for p in args.data) + '\n'
                      + f'theta_e: {float(doc["theta_fp_eq_fn"])}\n')
        print(f'wrote {pp}', file=sys.stderr)
    if args.json:
        json.dump(doc, sys.stdout, indent=1, allow_nan=False)
        sys.stdout.write('\n')
    else:
        eq, fe = doc['at_theta_fp_eq_fn'], doc['at_theta_min_fill_error']
        print(f'{doc["n_samples"]} samples ({doc["n_vib"]} on vibrating tiles) from '
              f'{len(records.run_names)} run(s); f* = {doc["f_star"]:.3f}')
        print(f'FP = FN at theta_E = {eq["theta"]:.3f}: FP {eq["fp"]}, FN {eq["fn"]}, '
              f'|f - f*| = {eq["fill_error"]:.4f}')
        print(f'least |f - f*| at theta_E = {fe["theta"]:.3f}: FP {fe["fp"]}, FN {fe["fn"]}, '
              f'|f - f*| = {fe["fill_error"]:.4f}')
        rc = doc['row_convention']
        print(f'energy separation AUC: {rc["auc"]:.3f} (rows from y = 0 would give '
              f'{rc["auc_rows_from_y0"]:.3f})')
    return 0
