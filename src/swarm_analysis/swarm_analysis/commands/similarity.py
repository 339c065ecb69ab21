"""``swarm-analysis similarity``: the paper's three sim-vs-real Pearson correlations.

Example::

    swarm-analysis similarity --real CAL_1.csv --real CAL_2.csv --sim sim_samples.csv --json

``--real`` and ``--sim`` take sample files (the authors' CSV or our sample-record CSV/Parquet,
e.g. written by ``swarm_analysis.core.realdata.write_records``); each file is one or more runs.
``--out DIR`` writes similarity.json and the figures. Binning: see
``swarm_analysis.core.similarity`` and docs/calibration.md.

``--simulate`` runs the batch engine instead of reading ``--sim`` files: the paper's calibration
set-up (5 robots, u-, [gamma, gamma0, tau, theta_c] = [5000, 2000, 1500, 60], collision avoidance
inside tau, 20 min, no early stop; ``swarm_analysis.core.similarity.CALIBRATION_RUN``) on the
``--world`` pattern, ``--trials`` trials of ``--seed``; ``--set KEY=VALUE`` overrides any robot
parameter (e.g. ``--set tau_ms=2000 --set pause_ms=1000``); ``--save-sim FILE`` keeps the
simulated samples as a record file.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
import sys

import yaml

from swarm_analysis.commands.run import spec_option
from swarm_analysis.core.realdata import (
    concat,
    json_safe,
    load_records,
    read_world,
    write_records,
)
from swarm_analysis.core.similarity import (
    CALIBRATION_RUN,
    compare,
    edge_report,
    plot_similarity,
    simulate_samples,
)
from swarm_analysis.node_params import T_END
from swarm_robot.core.params import SEED


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register the sub-command."""
    p = subparsers.add_parser(
        'similarity', help='Pearson r of sample distribution / gaps, real vs simulated',
        description="Compare real and simulated runs by the paper's three measures: the "
                    'sample distribution over tiles, the time and the distance between '
                    'consecutive samples (docs/calibration.md).')
    p.add_argument('--real', action='append', required=True, metavar='FILE',
                   help='real samples (CSV of the real swarm, or sample records); repeat')
    p.add_argument('--sim', action='append', default=[], metavar='FILE',
                   help='simulated samples (sample-record CSV/Parquet); repeat')
    p.add_argument('--simulate', action='store_true',
                   help='simulate the calibration runs with the batch engine')
    p.add_argument('--world', help='world.txt of the simulated arena (with --simulate)')
    p.add_argument('--trials', type=int, default=3, help='simulated trials (3)')
    spec_option(p, '--seed', 'seed', SEED, 0)
    spec_option(p, '--t-end', 't_end', T_END, 1200.0)
    p.add_argument('--sensor', default='accelerometer', help='sensor model of the simulation')
    p.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                   help='override a robot parameter of the simulated runs; repeat')
    p.add_argument('--physical', metavar='YAML',
                   help='physical-robot model (swarm-analysis fit-physical) for --simulate')
    p.add_argument('--params', metavar='YAML',
                   help='robot parameter file (flat names, e.g. theta_e: 1.425) for --simulate')
    p.add_argument('--theta-e', type=float, default=None,
                   help='threshold for the real observations in the edge report (default: the '
                        "simulated robots' theta_e)")
    p.add_argument('--save-sim', metavar='FILE',
                   help='write the simulated samples (.csv/.parquet)')
    p.add_argument('--json', action='store_true', help='print the result as JSON on stdout')
    p.add_argument('--out', metavar='DIR', help='write similarity.json and figures')
    p.add_argument('--time-bin', type=float, default=0.5, help='time bin in s (0.5)')
    p.add_argument('--time-max', type=float, default=15.0, help='time range end in s (15)')
    p.add_argument('--dist-bin', type=float, default=0.01, help='distance bin in m (0.01)')
    p.add_argument('--dist-max', type=float, default=0.30, help='distance range end in m (0.3)')
    p.add_argument('--wall-bin', type=float, default=0.025, help='wall-distance bin in m')
    p.add_argument('--wall-max', type=float, default=0.5, help='wall-distance range end in m')
    p.add_argument('--tiles-per-side', type=int, default=5, help='arena tiles per side (5)')
    p.add_argument('--size-m', type=float, default=1.0, help='arena edge length in m (1.0)')
    p.set_defaults(func=run)
    return p


def parse_sets(items) -> dict:
    """``KEY=VALUE`` strings -> dict, values parsed as YAML scalars (2000, true, none)."""
    out = {}
    for item in items:
        key, sep, value = item.partition('=')
        if not sep or not key:
            raise ValueError(f'--set {item!r}: expected KEY=VALUE')
        out[key.strip()] = yaml.safe_load(value)
    return out


def simulated_params(physical: dict | None, params_file: str | None, sets) -> dict:
    """Robot parameters of a simulated calibration run: ``CALIBRATION_RUN``, then the
    physical model's ``robot`` overrides, then the ``--params`` file, then ``--set`` items."""
    params = dict(CALIBRATION_RUN)
    params.update((physical or {}).get('robot', {}))
    if params_file:
        params.update(yaml.safe_load(Path(params_file).read_text()) or {})
    params.update(parse_sets(sets))
    return params


def run(args: argparse.Namespace) -> int:
    """Compute the similarity; 0 on success."""
    kw = {'size_m': args.size_m, 'tiles_per_side': args.tiles_per_side}
    reals = [load_records(p, **kw) for p in args.real]
    real = concat(reals)
    parts = [load_records(p, **kw) for p in args.sim]
    sim_params = None
    physical = None
    if args.physical:
        physical = yaml.safe_load(Path(args.physical).read_text()) or {}
    if args.simulate:
        if not args.world:
            raise ValueError('--simulate needs --world (the pattern of the simulated arena)')
        sim_params = simulated_params(physical, args.params, args.set)
        print(f'simulating {args.trials} trial(s) of {args.t_end:g} s ...', file=sys.stderr)
        simulated = simulate_samples(sim_params, args.seed, args.trials, args.t_end,
                                     args.world, args.sensor, physical=physical)
        if args.save_sim:
            write_records(simulated, args.save_sim)
        parts.append(simulated)
    if not parts:
        raise ValueError('give simulated samples with --sim FILE, or --simulate')
    sim = concat(parts)
    bins = (args.time_bin, args.time_max, args.dist_bin, args.dist_max, args.wall_bin,
            args.wall_max)
    result = compare(real, sim, *bins)
    doc = json_safe(result.to_dict())
    if len(reals) >= 2:
        doc['ceiling'] = json_safe(compare(reals[0], reals[1], *bins).to_dict(vectors=False))
        doc['ceiling']['runs'] = [str(args.real[0]), str(args.real[1])]
    doc['per_real'] = {str(p): json_safe(compare(r, sim, *bins).to_dict(vectors=False))
                       for p, r in zip(args.real, reals)}
    if args.world:
        from swarm_robot.core.params import config_from_dict
        theta_sim = config_from_dict(sim_params or {}).sensing.theta_e
        theta_real = theta_sim if args.theta_e is None else args.theta_e
        doc['edges'] = json_safe(edge_report(real, sim, read_world(args.world,
                                                                   args.tiles_per_side),
                                             theta_real, theta_sim))
    doc['inputs'] = {'real': [str(p) for p in args.real], 'sim': [str(p) for p in args.sim],
                     'physical': args.physical,
                     'simulated': None if sim_params is None else {
                         'params': sim_params, 'trials': args.trials, 'seed': args.seed,
                         't_end_s': args.t_end, 'sensor': args.sensor, 'world': args.world}}
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / 'similarity.json').write_text(json.dumps(doc, indent=1, allow_nan=False) + '\n')
        figs = plot_similarity(result, out, args.tiles_per_side)
        print(f'wrote {out / "similarity.json"} and {len(figs)} figure files to {out}',
              file=sys.stderr)
    if args.json:
        json.dump(doc, sys.stdout, indent=1, allow_nan=False)
        sys.stdout.write('\n')
    else:
        c = doc['counts']
        print(f'real: {c["samples_real"]} samples, sim: {c["samples_sim"]} samples')
        keys = ('r_tiles', 'r_time_between_samples', 'r_distance_between_samples',
                'r_wall_distance')
        rows = [('sim vs all real', doc)]
        if 'ceiling' in doc:
            rows.insert(0, ('real vs real (ceiling)', doc['ceiling']))
        rows += [(f'sim vs {Path(p).name}', d) for p, d in doc['per_real'].items()]
        print(f'{"Pearson r":<28} {"tiles":>7} {"time":>7} {"dist":>7} {"wall":>7}')
        for name, d in rows:
            print(f'{name:<28} ' + ' '.join(f'{d[k]:>7.3f}' for k in keys))
        if 'edges' in doc:
            e = doc['edges']
            print(f"error rate <2 cm / >5 cm from the other type: real "
                  f"{e['real']['error_near']:.3f} / {e['real']['error_far']:.3f}, sim "
                  f"{e['sim']['error_near']:.3f} / {e['sim']['error_far']:.3f}")
            if 'ks_vibrating_near' in e:
                k = e['ks_vibrating_near']
                print(f"vibrating-tile energies <2 cm from an edge: KS {k['statistic']:.3f}, "
                      f"p = {k['p']:.3g} (medians real {k['median_real']:.2f}, sim "
                      f"{k['median_sim']:.2f})")
    return 0
