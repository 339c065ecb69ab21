"""``swarm-analysis bench``: throughput of the batch engine (swarm_sim.core.batch).

Runs ``--trials`` trials (one or more counts) of ``--seed`` with the paper's parameters (P*) at
``--fill`` and prints, per count, robot-steps per second (active robots x steps / wall time),
simulated trial-seconds per second, the wall and CPU time and where the CPU time went (the
machine may be shared: robot_steps_per_cpu_s is the rate per second of this process's own
CPU time). With ``--json`` one JSON
object per count and line, e.g.
``{"robot_steps_per_s": ..., "sim_seconds_per_s": ..., "trials": 480, "dt": 0.05, ...}``.
``trials_per_s`` is trials / wall s; ``--sensor`` picks the sensor model (default ideal); the
1-minute load average is recorded (``load_avg_1min``). The process is pinned to one CPU
(``--cpu``) so the numbers are one core's. A one-trial
warm-up batch runs first (loading the compiled kernels, building the belief table); its time
is reported as ``warmup_s`` and not counted in the rates.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os

import numpy as np

from swarm_analysis.commands.run import spec_option
from swarm_analysis.core.machine import describe as describe_machine
from swarm_analysis.node_params import T_END
from swarm_robot.core.params import DT, N_ROBOTS, SEED
from swarm_sim.core.world import WorldConfig

PSO_BUDGET_TRIALS = 30 * 50 * 16   # particles x iterations x re-evaluations (PAPER.md)




def measure(trials: int, dt: float, t_end: float = 1200.0, seed: int = 1, fill: float = 0.48,
            strategy: str = 'none', n_robots: int = 5, preset_name: str = 'paper',
            sensor: str = 'ideal') -> dict:
    """Run one batch and return the throughput record."""
    from swarm_robot.core.params import preset
    from swarm_sim.core.batch import run_batch

    cfg = preset(preset_name)
    cfg = dataclasses.replace(cfg, strategy=dataclasses.replace(cfg.strategy,
                                                                strategy=strategy))
    world = WorldConfig(n_robots=n_robots, fill=fill, dt=dt, sensor=sensor)
    res = run_batch(cfg, seed, trials, world, t_end=t_end)
    wall = res.wall_s
    dec = [r['decision_time'] for r in res.records]
    out = {
        'robot_steps_per_s': res.robot_steps / wall,
        'sim_seconds_per_s': res.sim_seconds / wall,
        'robot_steps_per_cpu_s': res.robot_steps / res.cpu_s,
        'trials_per_s': trials / wall,
        'trials_per_cpu_s': trials / res.cpu_s,
        'trials': trials,
        'sensor': sensor,
        'dt': dt,
        't_end': t_end,
        'n_robots': n_robots,
        'strategy': strategy,
        'fill': fill,
        'seed': seed,
        'wall_s': wall,
        'cpu_s': res.cpu_s,
        'robot_steps': res.robot_steps,
        'steps': res.steps,
        'mean_decision_time_s': float(np.mean(dec)),
        'all_decided': float(np.mean([r['all_decided'] for r in res.records])),
        'profile_s': {k: round(v, 3) for k, v in res.profile.items()},
        'pso_budget_estimate_s': wall * PSO_BUDGET_TRIALS / trials / 2.0,
        'machine': describe_machine(),
        'load_avg_1min': os.getloadavg()[0],
    }
    return out


def warm_up(sensor: str = 'ideal') -> float:
    """Run a one-trial, one-second batch (kernel loading, belief table); return its wall s."""
    import time

    from swarm_robot.core.params import preset
    from swarm_sim.core.batch import run_batch
    t0 = time.perf_counter()
    run_batch(preset('paper'), 0, 1, WorldConfig(sensor=sensor), t_end=5.0)
    from swarm_robot.core.belief import integer_table
    integer_table().ensure(integer_table().n_max)
    return time.perf_counter() - t0


def _pin(cpu: int | None) -> None:
    if cpu is None or not hasattr(os, 'sched_setaffinity'):
        return
    allowed = sorted(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {cpu if cpu in allowed else allowed[0]})


def run(args: argparse.Namespace) -> int:
    """Measure every requested trial count; print a table or JSON lines."""
    for n in args.trials:
        if n < 1:
            raise ValueError(f'--trials {n} is out of range: must be >= 1')
    if not (1e-4 <= args.dt <= 0.2):
        raise ValueError(f'--dt {args.dt} is out of range: must be in [0.0001, 0.2]')
    _pin(args.cpu)
    warm = warm_up(args.sensor)
    rows = [measure(n, args.dt, args.t_end, args.seed, args.fill, args.strategy, args.robots,
                    sensor=args.sensor)
            for n in args.trials]
    for r in rows:
        r['warmup_s'] = warm
    if args.json:
        for r in rows:
            print(json.dumps(r))
        return 0
    print(f'machine: {rows[0]["machine"]}; warm-up (kernels, belief table) {warm:.2f} s')
    print(f'sensor: {args.sensor}; load average (1 min): {rows[0]["load_avg_1min"]:.2f}')
    print(f'{"trials":>7} {"dt s":>6} {"robot-steps/s":>14} {"per CPU s":>10} {"sim-s/s":>9} '
          f'{"trials/s":>9} {"wall s":>8} {"mean T_d s":>10}')
    for r in rows:
        print(f'{r["trials"]:>7} {r["dt"]:>6g} {r["robot_steps_per_s"]:>14.3e} '
              f'{r["robot_steps_per_cpu_s"]:>10.3e} {r["sim_seconds_per_s"]:>9.0f} '
              f'{r["trials_per_s"]:>9.1f} {r["wall_s"]:>8.2f} {r["mean_decision_time_s"]:>10.1f}')
    return 0


def add_parser(sub) -> argparse.ArgumentParser:
    """Register ``bench`` on the sub-command parsers."""
    p = sub.add_parser('bench', help='throughput of the batch engine (robot-steps/s)',
                       description=__doc__.split('\n\n')[0])
    p.add_argument('--trials', type=int, nargs='+', default=[1, 16, 480],
                   help='trial counts to measure (default: 1 16 480)')
    spec_option(p, '--dt', 'dt', DT, 0.05)
    spec_option(p, '--t-end', 't_end', T_END, 1200.0)
    spec_option(p, '--seed', 'seed', SEED, 1)
    spec_option(p, '--fill', 'fill', WorldConfig.SPECS['fill'], 0.48)
    spec_option(p, '--robots', 'n_robots', N_ROBOTS, 5)
    p.add_argument('--strategy', choices=('none', 'positive', 'soft'), default='none')
    p.add_argument('--sensor', default='ideal',
                   help='sensor model (ideal, gamma, accelerometer; default ideal)')
    p.add_argument('--cpu', type=int, default=0,
                   help='pin to this CPU (default 0; -1 = do not pin)')
    p.add_argument('--json', action='store_true', help='one JSON object per line')
    p.set_defaults(func=lambda a: run(_fix(a)))
    return p


def _fix(args):
    if args.cpu is not None and args.cpu < 0:
        args.cpu = None
    return args
