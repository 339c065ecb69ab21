"""Micro-benchmark of the robot core (swarm_robot.core) at the batch engine's sizes.

Prints one table: function, rows, CPU microseconds per call (best of a few repeats), and the
machine. Run: PYTHONPATH=src/swarm_robot .venv/bin/python benchmarks/bench_core.py [--quick]

Scenario per 50 ms step at 2400 rows (480 trials x 5 robots): the walk on all rows, with a
wall ahead of 0.5 % of the rows each step; about 48 own samples (one per robot per ~2.5 s:
tau 2.025 s + 0.5 s pause), so observe/make_message on 48 rows and integrate on 192 (each
sample heard by the 4 other robots of its trial).
"""

from __future__ import annotations

import argparse
from dataclasses import replace
import os
import platform
import sys
import time

import numpy as np
from scipy.special import betainc

from swarm_robot.core import brain
from swarm_robot.core.params import preset, StrategyParams, WalkParams
from swarm_robot.core.rng import Streams
from swarm_robot.core.vibration import rms_energy, StreamingDetector
from swarm_robot.core.walk import walk_step, WalkState


def best_us(fn, calls: int, repeats: int) -> float:
    """Best mean CPU time per call over ``repeats`` runs of ``calls`` calls, microseconds.

    CPU time of this process (``time.process_time``), so that other processes on a shared
    machine disturb the figure less than they would wall-clock time.
    """
    best = float('inf')
    for _ in range(repeats):
        t0 = time.process_time()
        for _ in range(calls):
            fn()
        best = min(best, (time.process_time() - t0) / calls)
    return best * 1e6


def bench_walk(n: int, calls: int, repeats: int, wall_p: float = 0.005) -> float:
    cfg = preset('paper')
    s = Streams.from_seed(1, n)
    st = WalkState.new(n, s, cfg.walk)
    rng = np.random.default_rng(0)
    tofs = []
    for _ in range(64):
        t = np.full((n, 3), np.inf)
        t[rng.random(n) < wall_p, 0] = 20.0
        tofs.append(t)
    k = [0]

    def step():
        walk_step(st, tofs[k[0] & 63], 0.05, cfg.walk, s)
        k[0] += 1
    for _ in range(400):               # reach the steady mix of modes
        step()
    return best_us(step, calls, repeats)


def brain_setup(n: int, strategy: str = 'soft'):
    cfg = replace(preset('paper'), strategy=StrategyParams(strategy=strategy))
    st = brain.BrainState.new(n, cfg.decision)
    rng = np.random.default_rng(1)
    # mid-trial counts: ~200 own samples, ~800 received
    st.n_own[:] = 200
    st.n_recv[:] = 800
    st.alpha[:] = 1 + rng.integers(400, 600, n)
    st.beta[:] = 1 + 1000 - (st.alpha - 1)
    st.p[:] = betainc(st.alpha, st.beta, 0.5)
    return cfg, st, Streams.from_seed(2, n), rng


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--quick', action='store_true', help='fewer calls (noisier)')
    args = ap.parse_args(argv)
    calls, repeats = (200, 3) if args.quick else (1000, 5)
    rows_out = []

    for n in (1, 2400, 24000):
        c = max(20, calls * 2400 // max(n, 2400))
        rows_out.append(('walk_step (paper, 0.5% walls)', n, bench_walk(n, c, repeats)))
    for n in (2400,):
        rows_out.append(('walk_step (no events)', n, bench_walk_quiet(n, calls, repeats)))

    n = 2400
    cfg, st, s, rng = brain_setup(n)
    obs_rows = [np.sort(rng.choice(n, 48, replace=False)) for _ in range(32)]
    recv_rows = [np.sort(rng.choice(n, 192, replace=False)) for _ in range(32)]
    obs = rng.integers(0, 2, 48).astype(np.int8)
    k = [0]

    def do_observe():
        brain.observe(st, obs_rows[k[0] & 31], obs, 100.0, cfg)
        k[0] += 1

    def do_message():
        brain.make_message(st, obs_rows[k[0] & 31], obs, cfg, s)
        k[0] += 1
    ones = rng.integers(0, 2, 192)
    tot = np.ones(192, dtype=np.int64)

    def do_integrate():
        brain.integrate(st, recv_rows[k[0] & 31], ones, tot, 100.0, cfg)
        k[0] += 1
    rows_out.append(('observe', 48, best_us(do_observe, calls, repeats)))
    rows_out.append(('make_message (soft)', 48, best_us(do_message, calls, repeats)))
    rows_out.append(('integrate', 192, best_us(do_integrate, calls, repeats)))
    cfg1, st1, s1, _ = brain_setup(1)
    r0 = np.array([0])
    o1 = np.array([1], dtype=np.int8)
    rows_out.append(('observe', 1, best_us(
        lambda: brain.observe(st1, r0, o1, 1.0, cfg1), calls, repeats)))
    rows_out.append(('make_message (soft)', 1, best_us(
        lambda: brain.make_message(st1, r0, o1, cfg1, s1), calls, repeats)))
    rows_out.append(('integrate', 1, best_us(
        lambda: brain.integrate(st1, r0, o1, [1], 1.0, cfg1), calls, repeats)))
    rows_out.append(('Streams.uniform', 48, best_us(
        lambda: s.uniform(obs_rows[0]), calls, repeats)))

    x = np.random.default_rng(3).normal(9.81, 0.5, (48, 175))
    rows_out.append(('rms_energy (175 samples)', 48, best_us(
        lambda: rms_energy(x, cfg.sensing), calls // 4, repeats)))
    det = StreamingDetector(1, cfg.sensing)
    chunk = x[:1, :35]
    rows_out.append(('StreamingDetector.feed (35 samples)', 1, best_us(
        lambda: det.feed([0], chunk), calls, repeats)))

    width = max(len(r[0]) for r in rows_out)
    print(f'swarm_robot.core micro-benchmark ({"quick" if args.quick else "full"})')
    print(f'machine: {platform.platform()}, {platform.processor() or platform.machine()}, '
          f'os.cpu_count()={os.cpu_count()}, Python {sys.version.split()[0]}, '
          f'numpy {np.__version__}')
    print(f'{"function":<{width}}  {"rows":>6}  {"us/call":>9}  {"ns/row":>8}')
    for name, rows, us in rows_out:
        print(f'{name:<{width}}  {rows:>6}  {us:>9.1f}  {1000 * us / rows:>8.1f}')
    per_step = {r[0]: r[2] for r in rows_out if r[1] in (48, 192, 2400)}
    core = (per_step['walk_step (paper, 0.5% walls)'] + per_step['observe']
            + per_step['make_message (soft)'] + per_step['integrate'])
    print(f'robot core per 50 ms step at 2400 rows (walk + 48 observe/message + 192 '
          f'integrate): {core:.0f} us = {2400 / core:.1f} M robot-steps/s')
    return 0


def bench_walk_quiet(n: int, calls: int, repeats: int) -> float:
    """walk_step with no events at all: the fixed cost of the full-array operations."""
    p = WalkParams(tau_ms=1e6, gamma0_ms=1e6, gamma_ms=0.0, run_max_s=1e5)
    s = Streams.from_seed(1, n)
    st = WalkState.new(n, s, p)
    tof = np.full((n, 3), np.inf)
    return best_us(lambda: walk_step(st, tof, 0.05, p, s), calls, repeats)


if __name__ == '__main__':
    sys.exit(main())
