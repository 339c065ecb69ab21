"""The paper preset's decision times and accuracies, against the conventions it replaced.

    python benchmarks/paper_conventions.py [--trials 2000] [--seed 2024] [--fill 0.48]

For none / positive / soft at P* (the paper preset), the same trials (seed, trial indices:
paired patterns, start poses, motor offsets, streams) run twice in the batch engine:

- ``paper``: the paper's conventions (docs/algorithm.md, "The paper's conventions"): a sample
  every tau of the robot's clock (pause and collision avoidance inside tau), the belief and
  decision only after an own sample, accuracy at the swarm's decision time;
- ``before``: the defaults this project had before (pause and avoidance outside tau, the
  decision also checked after every received message, accuracy at each robot's decision).

Prints mean decision time and accuracy with 95 % confidence intervals (normal approximation,
1.96 standard errors) per strategy and convention, the paired change of the mean decision time
(paper - before, with its CI), and the machine.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import platform
import time

import numpy as np

from swarm_robot.core.params import preset
from swarm_sim.core.batch import run_batch
from swarm_sim.core.world import WorldConfig


def _ci(x: np.ndarray) -> tuple[float, float]:
    return float(x.mean()), 1.96 * float(x.std(ddof=1)) / math.sqrt(x.size)


def configs(strategy: str) -> dict:
    paper = preset('paper')
    paper = dataclasses.replace(paper, strategy=dataclasses.replace(paper.strategy,
                                                                    strategy=strategy))
    before = dataclasses.replace(
        paper, walk=dataclasses.replace(paper.walk, ca_in_tau=False, pause_in_tau=False),
        decision=dataclasses.replace(paper.decision, decide_on_own_sample_only=False,
                                     accuracy_at='decision'))
    return {'paper': paper, 'before': before}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--trials', type=int, default=2000)
    ap.add_argument('--seed', type=int, default=2024)
    ap.add_argument('--fill', type=float, default=0.48)
    args = ap.parse_args(argv)
    world = WorldConfig(fill=args.fill)
    print(f'# machine: {platform.processor() or platform.machine()}, '
          f'{platform.python_implementation()} {platform.python_version()}; '
          f'{args.trials} paired trials per strategy, seed {args.seed}, f = {args.fill}')
    print('| strategy | conventions | mean decision time (s) | accuracy | undecided | '
          'wall (s) |')
    print('|---|---|---:|---:|---:|---:|')
    changes = {}
    for strategy in ('none', 'positive', 'soft'):
        times = {}
        for name, cfg in configs(strategy).items():
            t0 = time.perf_counter()
            recs = run_batch(cfg, args.seed, args.trials, world).records
            wall = time.perf_counter() - t0
            d = np.array([r['decision_time'] for r in recs])
            a = np.array([r['accuracy'] for r in recs])
            und = np.mean([not r['all_decided'] for r in recs])
            times[name] = d
            md, cd = _ci(d)
            ma, ca = _ci(a)
            print(f'| {strategy} | {name} | {md:.1f} +- {cd:.1f} | {ma:.3f} +- {ca:.3f} | '
                  f'{und:.3f} | {wall:.1f} |')
        diff = times['paper'] - times['before']
        m, c = _ci(diff)
        changes[strategy] = (m, c, 100 * m / times['before'].mean())
    print()
    print('| strategy | paired change of the mean decision time, paper - before (s) | % |')
    print('|---|---:|---:|')
    for s, (m, c, pct) in changes.items():
        print(f'| {s} | {m:.1f} +- {c:.1f} | {pct:+.1f} |')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
