"""``swarm-analysis dashboard``: replay a recorded trial in the dashboard's page.

Example::

    swarm-analysis dashboard --bag results/trial_20260101_120000/bag --speed 4

Reads the bag's /arena, /sim/poses (or ``--poses-topic /tracker/poses``), /robot_<i>/state,
/swarm/broadcast and /trial/result (``swarm_analysis.core.bagio``) and serves the same page
as the live ``dashboard`` node (default http://127.0.0.1:8080/), with play / pause / speed /
seek controls; the clock is the trial's (the bag's receive times) and runs only while a page
is open. Runs until Ctrl-C. The
first line on stdout is the page's URL (``--port 0`` takes any free port).
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading

from swarm_analysis.core import dashboard as dash
from swarm_analysis.core.dashboard_server import DashboardServer

MAX_ROBOTS = 100


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register the sub-command."""
    p = subparsers.add_parser(
        'dashboard', help='replay a recorded trial (bag) in the live view',
        description='Serve the dashboard page for a recorded trial (rosbag2 folder), with '
                    'play, pause, speed and seek (README, "Watching a trial").')
    p.add_argument('--bag', required=True, metavar='DIR', help='the rosbag2 folder')
    p.add_argument('--host', default='127.0.0.1', help='address to serve on (default '
                   '127.0.0.1)')
    p.add_argument('--port', type=int, default=8080,
                   help='port of the page (default 8080; 0 = any free port)')
    p.add_argument('--speed', type=float, default=1.0,
                   help='replay speed, trial s per wall s (default 1)')
    p.add_argument('--paused', action='store_true', help='start paused at the beginning')
    p.add_argument('--poses-topic', choices=dash.POSE_TOPICS, default='/sim/poses',
                   help='robot poses: sim ground truth or the tracker (default /sim/poses)')
    p.set_defaults(func=run)
    return p


def load_replay(bag: str, poses_topic: str, speed: float, playing: bool) -> dash.Replay:
    """A Replay of the bag's dashboard topics (time = the recorder's stamps, s)."""
    from swarm_analysis.core.bagio import read_messages

    topics = list(dash.watched_topics(poses_topic)) + [
        f'/robot_{i}/state' for i in range(1, MAX_ROBOTS + 1)]
    msgs = ((r.topic, r.timestamp_ns * 1e-9, r.message) for r in read_messages(bag, topics))
    events, bad = dash.events_from_messages(msgs, poses_topic)
    if bad:
        print(f'swarm-analysis dashboard: {bad} malformed messages skipped', file=sys.stderr)
    return dash.Replay(events, speed=speed, playing=playing)


def run(args: argparse.Namespace) -> int:
    """Serve until interrupted; 0 on a clean stop."""
    replay = load_replay(args.bag, args.poses_topic, args.speed, not args.paused)
    last = [None]

    def tick(wall: float) -> None:
        # the replay's clock runs only while a page is open (so nobody misses the start)
        if last[0] is not None and server.clients > 0:
            replay.advance(wall - last[0])
        last[0] = wall

    server = DashboardServer(replay.view, args.host, args.port, on_tick=tick,
                             on_command=replay.command)
    try:
        url = server.start()
    except OSError as exc:
        raise ValueError(f'--port {args.port}: {exc}') from exc
    print(url, flush=True)
    print(f'replaying {args.bag}: {replay.t1 - replay.t0:.1f} s of trial time, '
          f'{len(replay.events)} messages; Ctrl-C to stop', file=sys.stderr, flush=True)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    while not stop.wait(0.5):
        pass
    server.stop()
    return 0
