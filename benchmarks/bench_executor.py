"""Benchmark: CPU a subscriber process spends per received message, by executor.

One process publishes rosgraph_msgs/Clock (best-effort, as the sim's /clock) at ``--hz``;
another receives it for ``--seconds`` with a trivial callback, spun one of three ways:

- ``events-future``: rclpy's EventsExecutor, ``spin_until_future_complete`` in 0.1 s slices
  (what ``swarm_robot.node_utils.spin`` does);
- ``events-once``: the EventsExecutor, one ``spin_once`` per callback;
- ``single``: the SingleThreadedExecutor, ``spin_once``.

The subscriber reads its threads' CPU time from /proc/self/task and reports microseconds per
message, for its main (Python) thread and for the middleware's threads. Prints a table with
the machine noted.

    python benchmarks/bench_executor.py [--hz 1000] [--seconds 5] [--modes ...] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import random
import subprocess
import sys
import time

MODES = ('events-future', 'events-once', 'single')


def thread_cpu() -> dict[str, float]:
    """CPU seconds of every thread of this process, by thread name (summed per name)."""
    tick = os.sysconf('SC_CLK_TCK')
    out: dict[str, float] = {}
    for tid in os.listdir('/proc/self/task'):
        try:
            stat = open(f'/proc/self/task/{tid}/stat').read()
        except OSError:
            continue
        name = 'main' if tid == str(os.getpid()) else stat[stat.index('(') + 1:
                                                             stat.rindex(')')].split('.')[0]
        fields = stat.rsplit(')', 1)[1].split()
        out[name] = out.get(name, 0.0) + (int(fields[11]) + int(fields[12])) / tick
    return out


def qos():
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    return QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)


def publisher(hz: float, seconds: float) -> int:
    import rclpy
    from rosgraph_msgs.msg import Clock
    rclpy.init()
    node = rclpy.create_node('bench_executor_pub')
    pub = node.create_publisher(Clock, '/bench_executor', qos())
    t_wait = time.monotonic() + 10.0
    while pub.get_subscription_count() < 1 and time.monotonic() < t_wait:
        time.sleep(0.05)
    msg, t0, i = Clock(), time.perf_counter(), 0
    while time.perf_counter() - t0 < seconds:
        i += 1
        msg.clock.sec = i
        pub.publish(msg)
        pause = t0 + i / hz - time.perf_counter()
        if pause > 0:
            time.sleep(pause)
    node.destroy_node()
    rclpy.shutdown()
    return 0


def subscriber(mode: str, seconds: float) -> int:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.experimental import EventsExecutor
    from rclpy.task import Future
    from rosgraph_msgs.msg import Clock
    rclpy.init()
    node = rclpy.create_node('bench_executor_sub')
    count = [0]
    node.create_subscription(Clock, '/bench_executor', lambda m: count.__setitem__(
        0, count[0] + 1), qos())
    ex = (SingleThreadedExecutor if mode == 'single' else EventsExecutor)(context=node.context)
    ex.add_node(node)

    def spin_for(duration):
        end = time.monotonic() + duration
        while time.monotonic() < end:
            if mode == 'events-future':
                ex.spin_until_future_complete(Future(), timeout_sec=0.1)
            else:
                ex.spin_once(timeout_sec=0.1)

    spin_for(1.5)  # matched and streaming
    before, count[0] = thread_cpu(), 0
    spin_for(seconds)
    after, n = thread_cpu(), max(1, count[0])
    main = after.get('main', 0.0) - before.get('main', 0.0)
    other = sum(v - before.get(k, 0.0) for k, v in after.items() if k != 'main')
    print(json.dumps({'mode': mode, 'messages': count[0], 'main_us': 1e6 * main / n,
                      'middleware_us': 1e6 * other / n}))
    ex.shutdown()
    node.destroy_node()
    rclpy.shutdown()
    return 0


def measure(mode: str, hz: float, seconds: float) -> dict:
    env = dict(os.environ, ROS_DOMAIN_ID=str(random.randint(120, 200)),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    me = [sys.executable, os.path.abspath(__file__)]
    sub = subprocess.Popen(me + ['--role', 'sub', '--modes', mode, '--seconds', str(seconds)],
                           env=env, stdout=subprocess.PIPE, text=True)
    pub = subprocess.Popen(me + ['--role', 'pub', '--hz', str(hz),
                                 '--seconds', str(seconds + 3.0)], env=env)
    try:
        out, _ = sub.communicate(timeout=seconds + 60)
        pub.wait(timeout=30)
    finally:
        for p in (sub, pub):
            if p.poll() is None:
                p.kill()
                p.wait()
    return json.loads(out.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--hz', type=float, default=1000.0)
    ap.add_argument('--seconds', type=float, default=5.0)
    ap.add_argument('--modes', nargs='+', choices=MODES, default=list(MODES))
    ap.add_argument('--role', choices=['bench', 'pub', 'sub'], default='bench',
                    help=argparse.SUPPRESS)
    ap.add_argument('--json', action='store_true')
    a = ap.parse_args(argv)
    if a.role == 'pub':
        return publisher(a.hz, a.seconds)
    if a.role == 'sub':
        return subscriber(a.modes[0], a.seconds)
    rows = [measure(m, a.hz, a.seconds) for m in a.modes]
    if a.json:
        print(json.dumps(rows, indent=2))
        return 0
    print(f'# executor benchmark: {platform.node()} {platform.machine()}, {os.cpu_count()} '
          f'cores, load {os.getloadavg()[0]:.1f}, python {platform.python_version()}')
    print(f'# rosgraph_msgs/Clock, best-effort, {a.hz:g} Hz for {a.seconds:g} s, one subscriber '
          'process with a trivial callback')
    print('| executor | messages | CPU us/message, main thread | CPU us/message, middleware '
          'threads |')
    print('|---|---:|---:|---:|')
    for r in rows:
        print(f'| {r["mode"]} | {r["messages"]} | {r["main_us"]:.0f} | '
              f'{r["middleware_us"]:.0f} |')
    return 0


if __name__ == '__main__':
    sys.exit(main())
