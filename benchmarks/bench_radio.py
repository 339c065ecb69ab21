"""Radio link budget and end-to-end latency of the swarm radio protocol (docs/radio-protocol.md).

    python benchmarks/bench_radio.py budget [--seconds 60]
    python benchmarks/bench_radio.py latency [--seconds 20] [--robots 5]   (needs the workspace)

``budget``: five virtual robots run in the discrete-event radio (swarm_sim.core.gateway) for
``--seconds`` of simulated time in each streaming mode; every payload is produced by the real
encoder. Printed per mode: payload bytes/s and packets/s per robot, the share of 250 kbps taken
by payload bits and by whole transactions (preamble, address, CRC, PLL settling, ACK), the
serial bytes/s at the PC, the unslotted-ALOHA success probability at that load, and the delay
of each packet's last sample until the gateway has it (p50/p99, ideal scheduler).

``latency``: a virtual gateway on a pty in a separate process, ``radio_bridge`` on a private
rclpy Context and domain, a subscriber to every ``/robot_i/accel``; latency of each sample from
the moment the virtual robot sampled it (the gateway's clock, which is the same monotonic
clock) to the subscriber callback, p50 / p99, for the first and the last sample of a batch.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, '..', 'src', 'swarm_sim'))
sys.path.insert(0, os.path.join(HERE, '..', 'src', 'swarm_robot'))

from swarm_sim.core import gateway as G  # noqa: E402
from swarm_sim.core import protocol as P  # noqa: E402

MODES = [
    # name, accel mode, gate, ToF Hz, windows aligned across robots
    ('xyz, always', P.ACCEL_XYZ, P.GATE_ALWAYS, 20, False),
    ('mag, always (default)', P.ACCEL_MAG, P.GATE_ALWAYS, 20, False),
    ('mag, always, ToF 10 Hz', P.ACCEL_MAG, P.GATE_ALWAYS, 10, False),
    ('xyz, stopped windows', P.ACCEL_XYZ, P.GATE_STOPPED, 20, False),
    ('xyz, windows aligned', P.ACCEL_XYZ, P.GATE_STOPPED, 20, True),
    ('mag, stopped windows', P.ACCEL_MAG, P.GATE_STOPPED, 20, False),
]


def machine() -> str:
    """One line about this machine."""
    return f'{platform.node()} {platform.machine()} {os.cpu_count()} cpu, ' \
           f'Python {platform.python_version()}'


class _Busy:
    """Wraps RadioSim._complete to sum channel time and per-packet sample delays."""

    def __init__(self, sim: G.RadioSim):
        self.sim = sim
        self.busy = 0.0
        self.bytes = {r.id: 0 for r in sim.robots}
        self.packets = {r.id: 0 for r in sim.robots}
        self.delay: list = []
        self.peak_window = 0.0
        orig = sim._complete
        start = sim._try_start

        def try_start(t):
            had = sim._tx
            start(t)
            if had is None and sim._tx is not None:
                tx = sim._tx
                self.busy += tx.end - t
                self.bytes[tx.robot.id] += len(tx.payload)
                self.packets[tx.robot.id] += 1

        def complete(t):
            tx = sim._tx
            out = orig(t)
            for _, f in out:
                m = f.message if isinstance(f, P.RadioRx) else None
                if isinstance(m, (P.AccelMag, P.AccelXyz)):
                    r = tx.robot
                    k = P.unwrap(m.tick, r.tick_at(t))
                    self.delay.append(t - r.tick_time(k + m.n - 1))
            return out

        sim._try_start = try_start
        sim._complete = complete


def budget(seconds: float, tau_s: float = 2.0, window_s: float = 0.5, n: int = 5,
           status_hz: int = 1) -> list[dict]:
    """Run every mode; return one row per mode."""
    rows = []
    for name, mode, gate, tof_hz, aligned in MODES:
        sim = G.make_sim(n, G.StillSource(), seed=1)
        meter = _Busy(sim)
        ep = P.BridgeEndpoint(range(1, n + 1))
        for i in range(1, n + 1):
            sim.from_pc(ep.start(i, mode, gate, tof_hz, status_hz), 0.0)
        wire = 0
        if gate == P.GATE_STOPPED:
            # pause-sample-move: each robot stops for window_s every tau_s; phases spread
            # evenly over tau unless aligned
            events = []
            for i in range(1, n + 1):
                t = 0.0 if aligned else (i - 1) * tau_s / n
                while t < seconds:
                    events += [(t, i, 0.0), (t + window_s, i, 0.05)]
                    t += tau_s
            for t, i, v in sorted(events):
                for _, f in sim.advance(t):
                    wire += len(P.encode_frame(f))
                sim.from_pc(ep.wheel(i, v, 0.0, timeout_s=0.0), t)
        for _, f in sim.advance(seconds):
            wire += len(P.encode_frame(f))
        d = np.array(meter.delay) if meter.delay else np.array([math.nan])
        share_air = meter.busy / seconds
        rows.append(dict(mode=name,
                         bytes_s=sum(meter.bytes.values()) / n / seconds,
                         packets_s=sum(meter.packets.values()) / n / seconds,
                         share_payload=sum(meter.bytes.values()) * 8 / seconds / 250e3,
                         share_air=share_air, aloha=math.exp(-2 * share_air),
                         serial_bytes_s=wire / seconds,
                         delay_p50_ms=1e3 * np.percentile(d, 50),
                         delay_p99_ms=1e3 * np.percentile(d, 99),
                         lost=sim.counters.lost_packets,
                         overflow=sum(r.overflow for r in sim.robots)))
    return rows


def print_budget(rows: list[dict], seconds: float) -> None:
    """Print the budget table."""
    print(f'# radio link budget, 5 robots, {seconds:.0f} s simulated, status 1 Hz, '
          f'tau 2 s / window 0.5 s in the gated modes, no loss, ideal scheduler')
    print(f'# machine: {machine()}')
    hdr = (f"{'mode':24s} {'B/s/robot':>9s} {'pkt/s/rb':>8s} {'payload%':>8s} {'air%':>6s} "
           f"{'ALOHA ok':>8s} {'serial B/s':>10s} {'delay p50':>9s} {'p99 ms':>7s} "
           f"{'lost':>5s} {'ovfl':>5s}")
    print(hdr)
    for r in rows:
        print(f"{r['mode']:24s} {r['bytes_s']:9.0f} {r['packets_s']:8.1f} "
              f"{100 * r['share_payload']:7.1f}% {100 * r['share_air']:5.1f}% "
              f"{100 * r['aloha']:7.0f}% {r['serial_bytes_s']:10.0f} "
              f"{r['delay_p50_ms']:9.2f} {r['delay_p99_ms']:7.2f} {r['lost']:5d} "
              f"{r['overflow']:5d}")


def _cpu_s(pid: int) -> float:
    """User + system CPU seconds of a process so far."""
    with open(f'/proc/{pid}/stat') as f:
        fields = f.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def latency(seconds: float, n: int, seed: int = 0) -> None:
    """Gateway process -> bridge process -> subscriber here; print latency percentiles."""
    import signal
    import subprocess
    import tempfile
    import time

    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import qos_profile_sensor_data

    from swarm_msgs.msg import AccelChunk

    src = os.path.join(HERE, '..', 'src')
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join([os.path.join(src, 'swarm_sim'),
                                         os.path.join(src, 'swarm_robot'),
                                         env.get('PYTHONPATH', '')])
    env['ROS_DOMAIN_ID'] = str(1 + int.from_bytes(os.urandom(1), 'little') % 101)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    link = os.path.join(tempfile.mkdtemp(prefix='bench-radio-'), 'ttyVGW0')
    procs = []

    def start(cmd, **kw):
        p = subprocess.Popen(cmd, env=env, **kw)
        procs.append(p)
        return p

    try:
        gw = start([sys.executable, '-m', 'swarm_sim.core.gateway', '--robots', str(n),
                    '--link', link, '--seed', str(seed), '--source', 'still',
                    '--duration', str(seconds + 30)], stdout=subprocess.PIPE, text=True)
        t0 = float(gw.stdout.readline().split('t0=')[1])
        bridge = start([sys.executable, '-m', 'swarm_sim.radio_bridge', '--ros-args',
                        '-p', f'port:={link}', '-p', f'n_robots:={n}', '--log-level', 'warn'])
        # the same robots as the gateway process made (same seed): clock errors and boots
        robots = G.make_sim(n, G.StillSource(), seed=seed).robots
        ctx = Context()
        rclpy.init(context=ctx, domain_id=int(env['ROS_DOMAIN_ID']))
        node = rclpy.create_node('bench_radio_probe', context=ctx)
        got = []
        for i in range(1, n + 1):
            node.create_subscription(AccelChunk, f'/robot_{i}/accel',
                                     lambda m: got.append((time.monotonic(), m)),
                                     qos_profile_sensor_data)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        t_end = time.monotonic() + 15.0
        while not got and time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.05)
        if not got:
            raise RuntimeError('no accel chunk within 15 s')
        warm = time.monotonic() + 3.0             # let the stamp clock filters converge
        while time.monotonic() < warm:
            ex.spin_once(timeout_sec=0.05)
        got.clear()
        cpu0 = {p.pid: _cpu_s(p.pid) for p in (gw, bridge)}
        t_start = time.monotonic()
        while time.monotonic() < t_start + seconds:
            ex.spin_once(timeout_sec=0.05)
        elapsed = time.monotonic() - t_start
        cpu = {p.pid: (_cpu_s(p.pid) - cpu0[p.pid]) / elapsed for p in (gw, bridge)}
        wall_minus_mono = time.clock_gettime(time.CLOCK_REALTIME) - time.monotonic()
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
                try:
                    p.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()

    first, last, err = [], [], []
    for t_rx, m in got:
        r = robots[m.robot_id - 1]
        stamp = m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec - wall_minus_mono - t0
        k = round(stamp * r._rate) + r.p.boot_ticks          # the chunk's first tick
        t_first = t0 + r.tick_time(k)
        first.append(t_rx - t_first)
        last.append(t_rx - t_first - (len(m.az) - 1) / r._rate)
        err.append(stamp + t0 - t_first)
    per_robot = len(got) / n / elapsed
    print(f'# sample -> subscriber latency: {n} virtual robots (gateway process) -> '
          f'radio_bridge (process) -> subscriber (this process), {elapsed:.0f} s, mag mode')
    print(f'# machine: {machine()}')
    print(f'chunks received: {len(got)} ({per_robot:.1f} per robot per s; 350/13 = 26.9 sent)')
    for name, v in (('last sample of a chunk', last), ('first sample of a chunk', first),
                    ('stamp error (stamp - true)', err)):
        a = 1e3 * np.array(v)
        print(f'{name:28s} p50 {np.percentile(a, 50):7.2f} ms  p99 {np.percentile(a, 99):7.2f} '
              f'ms  max {a.max():7.2f} ms')
    print(f'CPU: gateway process {100 * cpu[gw.pid]:.1f} %, radio_bridge process '
          f'{100 * cpu[bridge.pid]:.1f} % of one core')


def main(argv=None) -> int:
    """Command line."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('part', choices=['budget', 'latency'])
    ap.add_argument('--seconds', type=float, default=None)
    ap.add_argument('--robots', type=int, default=5)
    a = ap.parse_args(argv)
    if a.part == 'budget':
        s = a.seconds or 60.0
        print_budget(budget(s), s)
    else:
        latency(a.seconds or 20.0, a.robots)
    return 0


if __name__ == '__main__':
    sys.exit(main())
