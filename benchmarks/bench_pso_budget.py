"""Wall time of the paper's whole PSO budget on this machine (issue #4's second target).

    python benchmarks/bench_pso_budget.py [--iterations 50] [--particles 30] [--evals 16]
                                          [--workers 2] [--t-end 1200] [--dt 0.05]

A PSO-like budget without the PSO arithmetic: each iteration draws ``--particles`` random
parameter sets from the paper's search space (PAPER.md: gamma0 [2000, 15000] ms, gamma
[0, 15000] ms, tau [1000, 3000] ms, theta_c [50, 100] mm, theta_o [50, 200]; u-, f = 0.48) and
evaluates each on ``--evals`` random patterns: one batch of particles x evals trials (one
RobotConfig per trial), split in ``--workers`` equal parts run by a process pool (fork), each
part one ``run_batch`` call. Trials stop when every robot has decided, or at T_end. Prints
the wall time (from before the pool starts, so it includes the workers' start-up and kernel
loading), the robot-steps done, the rate per worker, and the machine's load average.
"""

from __future__ import annotations

import argparse
import dataclasses
import multiprocessing as mp
import os
import platform
import sys
import time

import numpy as np

BOUNDS = {'gamma0_ms': (2000.0, 15000.0), 'gamma_ms': (0.0, 15000.0),
          'tau_ms': (1000.0, 3000.0), 'theta_c_mm': (50.0, 100.0), 'theta_o': (50, 200)}


def particle_configs(rng: np.random.Generator, n: int) -> list:
    """``n`` RobotConfigs with parameters uniform in BOUNDS (theta_o rounded), strategy u-."""
    from swarm_robot.core.params import preset
    base = preset('paper')
    base = dataclasses.replace(base, strategy=dataclasses.replace(base.strategy,
                                                                  strategy='none'))
    out = []
    for _ in range(n):
        u = {k: rng.uniform(lo, hi) for k, (lo, hi) in BOUNDS.items()}
        walk = dataclasses.replace(base.walk, gamma0_ms=u['gamma0_ms'], gamma_ms=u['gamma_ms'],
                                   tau_ms=u['tau_ms'], theta_c_mm=u['theta_c_mm'])
        dec = dataclasses.replace(base.decision, theta_o=int(round(u['theta_o'])))
        out.append(dataclasses.replace(base, walk=walk, decision=dec))
    return out


def _task(args):
    cfgs, seed, trials, dt, t_end, fill = args
    from swarm_sim.core.batch import run_batch
    from swarm_sim.core.world import WorldConfig
    t0 = time.perf_counter()
    c0 = time.process_time()
    res = run_batch(cfgs, seed, trials, WorldConfig(fill=fill, dt=dt), t_end=t_end)
    costs = [r['cost'] for r in res.records]
    return (res.robot_steps, time.perf_counter() - t0, time.process_time() - c0, os.getpid(),
            float(np.mean(costs)))


def _warm(_):
    # load the cached kernels (and build the belief table) before the clock of a task starts
    from swarm_robot.core.params import preset
    from swarm_sim.core.batch import run_batch
    from swarm_sim.core.world import WorldConfig
    run_batch([preset('paper')], 0, [0], WorldConfig(dt=0.05), t_end=0.1)
    return os.getpid()


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--iterations', type=int, default=50)
    p.add_argument('--particles', type=int, default=30)
    p.add_argument('--evals', type=int, default=16)
    p.add_argument('--workers', type=int, default=2)
    p.add_argument('--t-end', type=float, default=1200.0)
    p.add_argument('--dt', type=float, default=0.05)
    p.add_argument('--fill', type=float, default=0.48)
    p.add_argument('--seed', type=int, default=2024)
    args = p.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    n_trials = args.particles * args.evals
    parts = np.array_split(np.arange(n_trials), args.workers)
    tasks = []
    for it in range(args.iterations):
        cfgs = particle_configs(rng, args.particles)
        per_trial = [cfgs[j // args.evals] for j in range(n_trials)]
        for part in parts:
            tasks.append(([per_trial[j] for j in part], args.seed + it, part.tolist(), args.dt,
                          args.t_end, args.fill))
    load0 = os.getloadavg()
    t0 = time.perf_counter()
    ctx = mp.get_context('fork')
    with ctx.Pool(args.workers) as pool:
        pool.map(_warm, range(args.workers), chunksize=1)
        t_warm = time.perf_counter() - t0
        out = pool.map(_task, tasks, chunksize=1)
    wall = time.perf_counter() - t0
    load1 = os.getloadavg()
    steps = sum(o[0] for o in out)
    cpu = sum(o[2] for o in out)
    task_wall = sum(o[1] for o in out)
    print(f'PSO-like budget: {args.iterations} iterations x {args.particles} particles x '
          f'{args.evals} evaluations = {args.iterations * n_trials} trials, T_end '
          f'{args.t_end:g} s, dt {args.dt:g} s, {args.workers} worker processes')
    print(f'wall time: {wall:.1f} s (worker start-up and kernel loading {t_warm:.2f} s)')
    print(f'robot-steps: {steps:.3e} ({steps / args.iterations / n_trials / 5:.0f} steps per '
          f'trial on average)')
    print(f'rate: {steps / wall:.3e} robot-steps/s in total, {steps / task_wall:.3e} per '
          f'worker-second of task wall time, {steps / cpu:.3e} per CPU second')
    print(f'mean trial cost over all particles: {np.mean([o[4] for o in out]):.3f}')
    print(f'machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, '
          f'Python {platform.python_version()}, numpy {np.__version__}; load average '
          f'before {load0[0]:.2f}, after {load1[0]:.2f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
