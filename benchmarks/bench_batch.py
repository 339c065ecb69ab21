"""Batch-engine benchmarks: throughput (``speed``) and the dt-convergence table (``dt-table``).

    python benchmarks/bench_batch.py speed [--trials 1 16 480] [--dt 0.05]
    python benchmarks/bench_batch.py dt-table [--trials 1000] [--dts 0.01 0.02 0.05]

``speed`` is ``swarm-analysis bench`` (same code) printed as a table. ``dt-table`` runs the same
trials of P* (paper preset, u-, f = 0.48, T_end = 1200 s) at every dt and prints the mean
decision time with its standard error, and the largest pairwise difference in units of the
combined standard error (the acceptance bound is 3). Results go to stdout as a Markdown table
(and to ``--json PATH`` if given). Run from the repository root with PYTHONPATH set to the
packages (see docs/batch-engine.md).
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import sys
import time

import numpy as np


def speed(args) -> int:
    import os

    from swarm_analysis.commands.bench import _pin, measure, warm_up
    _pin(args.cpu)
    warm = warm_up()
    load = os.getloadavg()[0]
    print('| trials | dt s | robot-steps/s (wall) | robot-steps/CPU-s | sim-s/s | wall s | '
          'CPU s | mean decision time s | wall s: setup, trial loop, records |')
    print('|---:|---:|---:|---:|---:|---:|---:|---:|---|')
    for n in args.trials:
        r = measure(n, args.dt, args.t_end, args.seed, 0.48, args.strategy)
        pr = r['profile_s']
        per = ', '.join(f'{pr[k]:.3f}' for k in ('setup', 'kernel', 'records'))
        print(f'| {n} | {args.dt:g} | {r["robot_steps_per_s"]:.3e} | '
              f'{r["robot_steps_per_cpu_s"]:.3e} | {r["sim_seconds_per_s"]:.0f} | '
              f'{r["wall_s"]:.2f} | {r["cpu_s"]:.2f} | {r["mean_decision_time_s"]:.0f} | '
              f'{per} |', flush=True)
    print(f'\nmachine: {r["machine"]}; pinned to CPU {args.cpu}; warm-up (kernel loading, '
          f'belief table) {warm:.2f} s; load average before {load:.2f}, after '
          f'{os.getloadavg()[0]:.2f}')
    return 0


def dt_table(args) -> int:
    from swarm_robot.core.params import preset
    from swarm_sim.core.batch import run_batch
    from swarm_sim.core.world import WorldConfig
    cfg = preset('paper')
    cfg = dataclasses.replace(cfg, strategy=dataclasses.replace(cfg.strategy,
                                                                strategy=args.strategy))
    rows = []
    for dt in args.dts:
        t0 = time.perf_counter()
        res = run_batch(cfg, args.seed, args.trials, WorldConfig(dt=dt, fill=0.48),
                        t_end=1200.0)
        d = np.array([r['decision_time'] for r in res.records])
        acc = np.array([r['accuracy'] for r in res.records])
        rows.append(dict(dt=dt, mean=float(d.mean()), se=float(d.std(ddof=1) / np.sqrt(d.size)),
                         accuracy=float(acc.mean()),
                         all_decided=float(np.mean([r['all_decided'] for r in res.records])),
                         wall_s=time.perf_counter() - t0, trials=int(d.size)))
        print(f'dt={dt}: done in {rows[-1]["wall_s"]:.0f} s', file=sys.stderr, flush=True)
    worst = max((abs(a['mean'] - b['mean']) / np.hypot(a['se'], b['se'])
                 for a, b in itertools.combinations(rows, 2)), default=0.0)
    print('| dt ms | trials | mean decision time s | SE s | mean accuracy | all decided | '
          'wall s |')
    print('|---:|---:|---:|---:|---:|---:|---:|')
    for r in rows:
        print(f'| {r["dt"] * 1000:g} | {r["trials"]} | {r["mean"]:.1f} | {r["se"]:.1f} | '
              f'{r["accuracy"]:.4f} | {r["all_decided"]:.3f} | {r["wall_s"]:.0f} |')
    print(f'\nlargest pairwise |difference| / combined SE: {worst:.2f} (bound 3)')
    if args.json:
        with open(args.json, 'w') as fh:
            json.dump(dict(rows=rows, worst_se=worst, strategy=args.strategy,
                           seed=args.seed), fh, indent=1)
    return 0 if worst < 3 else 1


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    sub = p.add_subparsers(dest='what', required=True)
    s = sub.add_parser('speed')
    s.add_argument('--trials', type=int, nargs='+', default=[1, 16, 480])
    s.add_argument('--dt', type=float, default=0.05)
    s.add_argument('--t-end', type=float, default=1200.0)
    s.add_argument('--seed', type=int, default=1)
    s.add_argument('--strategy', default='none')
    s.add_argument('--cpu', type=int, default=1, help='pin to this CPU (default 1)')
    s.set_defaults(func=speed)
    t = sub.add_parser('dt-table')
    t.add_argument('--trials', type=int, default=1000)
    t.add_argument('--dts', type=float, nargs='+', default=[0.01, 0.02, 0.05])
    t.add_argument('--seed', type=int, default=2024)
    t.add_argument('--strategy', default='none')
    t.add_argument('--json', default=None)
    t.set_defaults(func=dt_table)
    args = p.parse_args(argv)
    return args.func(args)


if __name__ == '__main__':
    sys.exit(main())
