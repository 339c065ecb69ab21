"""Benchmark of the live trial: real-time factor, CPU and memory per node.

Runs scripts/run_trial.sh (every node its own process, as users run it) for a fixed stretch of
sim time with a target real-time factor far above what the machine can do, so the sim runs as
fast as the graph lets it, and samples every node's CPU time (/proc/<pid>/stat) and memory
(PSS, /proc/<pid>/smaps_rollup) while it runs. Prints a table, with the machine noted.

    python benchmarks/bench_live.py [--robots 5 25] [--t-end 120] [--rtf 1000] [--lockstep]
        [--record default|all|none] [--repeat K] [--json]

--record default is run_trial.sh's own (every topic but the sim's accelerometer and ToF
streams), all adds those (--record-sensors), none records no bag. With --repeat K every size
runs K times; the table gives the median real-time factor with the range, and the nodes of the
median run. The achieved factor varies from run to run on a shared 2-core VM (seen: 3.6-5.5 for
25 robots within minutes), so repeat before comparing.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import platform
import subprocess
import sys
import tempfile
import time

ROOT = Path(__file__).resolve().parents[1]
TICK = os.sysconf('SC_CLK_TCK')


def cpu_s(pid: int) -> float | None:
    try:
        f = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
        return (int(f[11]) + int(f[12])) / TICK
    except (OSError, IndexError):
        return None


def pss_mb(pid: int) -> float | None:
    try:
        for line in Path(f'/proc/{pid}/smaps_rollup').read_text().splitlines():
            if line.startswith('Pss:'):
                return int(line.split()[1]) / 1024
    except OSError:
        return None
    return None


def run(robots: int, t_end: float, rtf: float, lockstep: bool, record: str) -> dict:
    out = Path(tempfile.mkdtemp(prefix='bench_live_')) / 'trial'
    cmd = ['bash', str(ROOT / 'scripts/run_trial.sh'), '--strategy', 'soft', '--fill', '0.48',
           '--seed', '1', '--robots', str(robots), '--t-end', str(t_end), '--rtf', str(rtf),
           '--out', str(out)]
    if lockstep:
        cmd.append('--lockstep')
    if record == 'none':
        cmd.append('--no-record')
    elif record == 'all':
        cmd.append('--record-sensors')
    env = dict(os.environ)
    env.pop('ROS_DOMAIN_ID', None)
    p = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                         text=True)
    pids: dict[str, int] = {}
    first: dict[str, float] = {}
    last: dict[str, float] = {}
    mem: dict[str, float] = {}
    t_first = t_last = None
    log = out / 'logs' / 'sim_node.log'
    while p.poll() is None:
        # CPU is counted from the first step (the sim logs 'clock started'): start-up and
        # kernel loading are not part of a trial's steady state
        started = t_first is not None or (log.is_file() and 'clock started' in log.read_text())
        pf = out / 'pids.txt'
        if pf.is_file():
            for line in pf.read_text().splitlines():
                name, pid = line.split()
                pids[name] = int(pid)
        # ... and ends with the trial (result.json), not with the shutdown of the nodes
        started = started and not (out / 'result.json').is_file()
        for name, pid in pids.items():
            c = cpu_s(pid)
            if c is None or not started:
                continue
            first.setdefault(name, c)
            last[name] = c
            m = pss_mb(pid)
            if m is not None:
                mem[name] = max(mem.get(name, 0.0), m)
        if started:
            t_last = time.monotonic()
            if t_first is None:
                t_first = t_last
        time.sleep(0.1)
    stderr = p.stderr.read()
    if not (out / 'result.json').is_file():
        raise RuntimeError(f'trial failed: {stderr[-2000:]}')
    res = json.loads((out / 'result.json').read_text())
    wall = max(1e-9, (t_last or 0.0) - (t_first or 0.0))
    nodes = {}
    for name in pids:
        if name in last:
            nodes[name] = {'cpu_s': last[name] - first[name], 'cpu_pct': 100 * (
                last[name] - first[name]) / wall, 'pss_mb': mem.get(name)}
    return {'robots': robots, 'lockstep': lockstep, 'record': record, 'rtf': res['rtf'],
            'end_reason': res['end_reason'],
            'sim_s': res['end_time'], 'nodes': nodes,
            'accel_chunks_lost': sum(r.get('accel_chunks_lost', 0) for r in res['robots']),
            'samples_missed': sum(r.get('samples_missed', 0) for r in res['robots']),
            'own_observations': sum(r.get('own_observations', 0) for r in res['robots'])}


def group(name: str) -> str:
    return 'robot_node (each)' if name.startswith('robot_') else name


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--robots', type=int, nargs='+', default=[5, 25])
    ap.add_argument('--t-end', type=float, default=120.0)
    ap.add_argument('--rtf', type=float, default=1000.0)
    ap.add_argument('--lockstep', action='store_true')
    ap.add_argument('--record', choices=['default', 'all', 'none'], default='default')
    ap.add_argument('--repeat', type=int, default=1)
    ap.add_argument('--json', action='store_true')
    a = ap.parse_args(argv)
    if a.repeat < 1:
        ap.error(f'--repeat {a.repeat} is not allowed: give at least 1')
    rows = []
    for n in a.robots:
        runs = sorted((run(n, a.t_end, a.rtf, a.lockstep, a.record) for _ in range(a.repeat)),
                      key=lambda r: r['rtf'] or 0.0)
        median = dict(runs[len(runs) // 2])
        median['rtf_all'] = [r['rtf'] for r in runs]
        rows.append(median)
    if a.json:
        print(json.dumps(rows, indent=2))
        return 0
    print(f'# live trial benchmark: {platform.node()} {platform.processor() or platform.machine()}'
          f', {os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}, python '
          f'{platform.python_version()}')
    print(f'# {a.t_end:g} s of sim time, target rtf {a.rtf:g}, '
          f'{"lock-step" if a.lockstep else "free-running"}, '
          + {'none': 'no bag', 'all': 'recording every topic',
             'default': "recording every topic but the sim's accel and ToF streams"}[a.record]
          + (f', median of {a.repeat} runs (range in brackets)' if a.repeat > 1 else ''))
    print('# CPU: from the first step to the end of the trial; PSS: the largest seen')
    print('| robots | achieved rtf | node | CPU % (of one core) | PSS MB |')
    print('|---:|---:|---|---:|---:|')
    for r in rows:
        agg: dict[str, list] = {}
        for name, v in r['nodes'].items():
            agg.setdefault(group(name), []).append(v)
        for k, (g, vs) in enumerate(sorted(agg.items())):
            cpu = sum(v['cpu_pct'] for v in vs) / len(vs)
            mem = [v['pss_mb'] for v in vs if v['pss_mb'] is not None]
            pss = f'{sum(mem) / len(mem):.0f}' if mem else '-'
            rtf = 'n/a (clock never ran)' if r['rtf'] is None else f'{r["rtf"]:.1f}'
            if len(r['rtf_all']) > 1:
                got = [x for x in r['rtf_all'] if x is not None] or [0.0]
                lo, hi = min(got), max(got)
                rtf += f' [{lo:.1f}-{hi:.1f}]'
            lead = f'| {r["robots"]} | {rtf} ' if k == 0 else '| | '
            print(f'{lead}| {g} | {cpu:.0f} | {pss} |')
    print()
    print('| robots | CPU % all nodes | own samples | sample windows missed | '
          'accel chunks lost |')
    print('|---:|---:|---:|---:|---:|')
    for r in rows:
        total = sum(v['cpu_pct'] for v in r['nodes'].values())
        print(f'| {r["robots"]} | {total:.0f} | {r["own_observations"]} | '
              f'{r["samples_missed"]} | {r["accel_chunks_lost"]} |')
    return 0


if __name__ == '__main__':
    sys.exit(main())
