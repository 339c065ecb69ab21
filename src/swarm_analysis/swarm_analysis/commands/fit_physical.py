"""``swarm-analysis fit-physical``: fit the physical-robot model to real runs.

Example::

    swarm-analysis fit-physical --data data/real-calibration/CAL_1.csv \\
        --data data/real-calibration/CAL_2.csv --out out/physical.yaml --json

Fits, from every tracker frame of the runs (``swarm_analysis.core.physical``): the sensing
standstill ``pause_ms`` and the driving time ``tau_ms`` between samples, the per-robot speed
factor range ``r_v_min`` / ``r_v_max`` and the per-sample speed spread, and the tracker's
frame period, each with a 95 % bootstrap interval (``--boot`` resamples, ``--seed``). ``--out``
writes the YAML that ``swarm-analysis similarity --simulate --physical FILE`` reads: ``robot``
(walk parameter overrides), ``world.body`` (speed factor range), ``tracker.frame_s``, with the
fitted values and their intervals under ``fitted``. With ``--world`` the ``robot.tau_ms``
written is corrected for the simulator's step timing (``physical.calibrate_tau``: the simulated
regular cycle made equal to the real one; the rounds are under ``tau_by_simulation``).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
import sys

import yaml

from swarm_analysis.core.physical import calibrate_tau, fit_physical
from swarm_analysis.core.realdata import json_safe


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register the sub-command."""
    p = subparsers.add_parser(
        'fit-physical', help='fit timing, speed spread, tracker frame to real runs',
        description='Fit the physical-robot model (sensing standstill, sample gap, speed '
                    'factor spread, tracker frame period) to real runs (docs/calibration.md).')
    p.add_argument('--data', action='append', required=True, metavar='CSV',
                   help="a real run (the authors' CSV with every tracker frame); repeat")
    p.add_argument('--speed-mps', type=float, default=0.05,
                   help='nominal forward speed the factors are relative to (0.05 m/s)')
    p.add_argument('--boot', type=int, default=500, help='bootstrap resamples (500)')
    p.add_argument('--seed', type=int, default=0, help='bootstrap seed (0)')
    p.add_argument('--world', metavar='TXT',
                   help="world.txt: also correct tau_ms for the simulator's step timing by "
                        'simulating the calibration run (one 20-min trial)')
    p.add_argument('--out', metavar='YAML', help='write the fitted model here')
    p.add_argument('--json', action='store_true', help='print the result as JSON on stdout')
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Fit and report; 0 on success."""
    res = fit_physical(args.data, args.speed_mps, args.boot, args.seed)
    if args.world:
        res = calibrate_tau(res, args.world, args.seed)
    res = json_safe(res)
    if args.out:
        out = Path(args.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text('# Physical-robot model fitted by swarm-analysis fit-physical '
                       '(docs/calibration.md)\n' + yaml.safe_dump(res, sort_keys=False))
        print(f'wrote {out}', file=sys.stderr)
    if args.json:
        json.dump(res, sys.stdout, indent=1)
        sys.stdout.write('\n')
    else:
        for k, v in res['fitted'].items():
            print(f'{k:>14} = {v["value"]:.4g}  (95 % [{v["ci95"][0]:.4g}, {v["ci95"][1]:.4g}])'
                  f'  {v["what"]}')
        if 'tau_by_simulation' in res:
            print(f"tau_ms for the simulator (its cycle = the real "
                  f"{res['tau_by_simulation']['real_cycle_s']:.3f} s): "
                  f"{res['robot']['tau_ms']:g}")
        a = res['authors_speed_factor']
        o = res['ours_speed_factor']
        print(f"speed factor: ours mean {o['mean']:.3f}, sd between robots "
              f"{o['sd_between_robots']:.3f}; the authors' 0.8 + Gamma(3.1, 0.095) clamped "
              f"[0.9, 1.5]: mean {a['mean']:.3f}, sd {a['sd']:.3f}")
    return 0
