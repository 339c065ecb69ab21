"""The dashboard's picture of a trial, without ROS: messages to JSON events, the trial view
they build, bag replay, and the MarkerArray content for RViz / Foxglove.

A message is read by its fields only (duck typing), so the same functions take rclpy messages
in the ``dashboard`` node and the messages ``swarm_analysis.core.bagio`` reads from a bag.

- ``to_event(topic, msg)`` turns one message of a topic the dashboard watches into a plain
  dict (``kind`` = arena | poses | state | broadcast | result), JSON-ready (NaN -> None).
- ``TrialView`` applies events and answers ``snapshot()`` (everything, for a page that just
  connected) and ``frame(cursor)`` (what changed since the cursor, for the pages' updates).
  Time is handed in: ``set_clock(sim_s, wall_s)`` also estimates the achieved real-time factor
  over the last ``RTF_WINDOW_S`` wall seconds.
- ``Replay`` plays a list of events (a bag) into a ``TrialView`` with play / pause / speed /
  seek; ``advance(wall_dt)`` moves its clock.
- ``belief_rgb(p)``: the one colour scale of a belief p = P(f < 0.5) (the page uses the same
  formula): linear in p from ``VIBRATING_RGB`` (p = 0, sure most tiles vibrate) to
  ``NON_VIBRATING_RGB`` (p = 1).
- ``arena_markers`` / ``robot_markers``: marker descriptions (dicts with the fields of
  visualization_msgs/Marker) that the node turns into MarkerArrays.
"""

from __future__ import annotations

from collections import deque
import math
import re
import threading

VIBRATING_RGB = (214, 39, 40)
NON_VIBRATING_RGB = (31, 119, 180)
UNDECIDED = -1
RTF_WINDOW_S = 3.0
BROADCASTS_KEPT = 200
TIMELINE_MIN_STEP = 0.01      # belief change that adds a timeline point (any decision change does)
ROBOT_RADIUS_M = 0.0325       # drawn robot radius, m (the robots are 6.5 cm across)
POSE_TOPICS = ('/sim/poses', '/tracker/poses')

_STATE_TOPIC = re.compile(r'^/robot_(\d+)/state$')


def _num(x) -> float | None:
    x = float(x)
    return None if math.isnan(x) or math.isinf(x) else x


def stamp_s(stamp) -> float:
    """Seconds of a builtin_interfaces/Time."""
    return int(stamp.sec) + int(stamp.nanosec) * 1e-9


def yaw_of(q) -> float:
    """Yaw about +z of a quaternion (x, y, z, w), rad in (-pi, pi]."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def belief_rgb(p: float | None) -> tuple:
    """Colour of belief ``p`` (None: grey)."""
    if p is None or not math.isfinite(p):
        return (128, 128, 128)
    p = min(1.0, max(0.0, float(p)))
    # rounded half up, as the page's Math.round
    return tuple(math.floor(a + (b - a) * p + 0.5)
                 for a, b in zip(VIBRATING_RGB, NON_VIBRATING_RGB))


def watched_topics(poses_topic: str = '/sim/poses') -> tuple:
    """The fixed topics the dashboard reads (robot states come on /robot_<i>/state)."""
    return ('/arena', poses_topic, '/swarm/broadcast', '/trial/result')


def to_event(topic: str, msg) -> dict | None:
    """The event of ``msg`` on ``topic`` (None for a topic the dashboard does not show); its
    time ``t`` is the message's own stamp. Raises ValueError for a message that does not fit
    its topic.
    """
    try:
        if topic == '/arena':
            n = int(msg.tiles_per_side)
            vib = [int(v) for v in msg.vibrating]
            if n < 1 or len(vib) != n * n or not float(msg.size_m) > 0:
                raise ValueError(f'/arena: {len(vib)} tiles for tiles_per_side={n}, '
                                 f'size_m={msg.size_m}')
            return {'kind': 'arena', 'size_m': float(msg.size_m), 'tiles': n,
                    'vibrating': vib, 'fill': _num(msg.fill), 'seed': int(msg.seed)}
        if topic in POSE_TOPICS:
            robots = []
            for i, p in enumerate(msg.poses):
                x, y = _num(p.position.x), _num(p.position.y)
                yaw = _num(yaw_of(p.orientation)) if x is not None else None
                robots.append({'id': i + 1, 'x': x, 'y': y, 'yaw': yaw})
            return {'kind': 'poses', 't': stamp_s(msg.header.stamp), 'robots': robots}
        m = _STATE_TOPIC.match(topic)
        if m:
            rid = int(m.group(1))
            if int(msg.robot_id) != rid:
                raise ValueError(f'{topic} carries robot_id={msg.robot_id}')
            belief = _num(msg.belief)
            if belief is not None and not 0.0 <= belief <= 1.0:
                raise ValueError(f'{topic}: belief={belief} is not in [0, 1]')
            return {'kind': 'state', 'id': rid, 't': stamp_s(msg.header.stamp),
                    'belief': belief, 'decision': int(msg.decision),
                    'decision_time': _num(msg.decision_time),
                    'alpha': _num(msg.alpha), 'beta': _num(msg.beta),
                    'own_observations': int(msg.own_observations),
                    'msgs_sent': int(msg.msgs_sent), 'msgs_received': int(msg.msgs_received)}
        if topic == '/swarm/broadcast':
            return {'kind': 'broadcast', 't': stamp_s(msg.stamp), 'sender': int(msg.sender_id),
                    'seq': int(msg.seq), 'value': int(msg.value), 'msg_kind': int(msg.kind)}
        if topic == '/trial/result':
            return {'kind': 'result', 't': stamp_s(msg.header.stamp),
                    'end_reason': str(msg.end_reason),
                    'decision_time': _num(msg.decision_time), 'accuracy': _num(msg.accuracy),
                    'all_decided': bool(msg.all_decided)}
    except (AttributeError, TypeError) as exc:
        raise ValueError(f'{topic}: not a message of the expected type ({exc})') from exc
    return None


class TrialView:
    """What the page shows of one trial, built from events (thread-safe)."""

    def __init__(self, mode: str = 'live'):
        self.mode = mode
        self._lock = threading.Lock()
        self.reset()

    def reset(self) -> None:
        """Forget every event (replay's seek backwards)."""
        with self._lock:
            self.replay: dict | None = None     # play state of a replay
            self.arena: dict | None = None
            self.arena_version = 0
            self.poses: dict | None = None
            self.states: dict[int, dict] = {}
            self.timeline: list = []            # [t, id, belief, decision]
            self.broadcasts: deque = deque(maxlen=BROADCASTS_KEPT)
            self.n_broadcasts = 0
            self.result: dict | None = None
            self.sim_s: float | None = None
            self.rtf: float | None = None
            self._clock_hist: deque = deque()
            self.malformed = 0

    # input --------------------------------------------------------------------------------

    def apply(self, ev: dict) -> None:
        """Take one event of ``to_event``."""
        with self._lock:
            kind = ev['kind']
            if kind == 'arena':
                self.arena = ev
                self.arena_version += 1
            elif kind == 'poses':
                self.poses = ev
            elif kind == 'state':
                before = self.states.get(ev['id'])
                self.states[ev['id']] = ev
                if (before is None or before['decision'] != ev['decision']
                        or _moved(before['belief'], ev['belief'])):
                    self.timeline.append([ev['t'], ev['id'], ev['belief'], ev['decision']])
            elif kind == 'broadcast':
                self.broadcasts.append(ev)
                self.n_broadcasts += 1
            elif kind == 'result':
                self.result = ev

    def set_clock(self, sim_s: float, wall_s: float, rtf: float | None = None) -> None:
        """Trial clock ``sim_s`` at wall time ``wall_s``; ``rtf`` given, or estimated."""
        with self._lock:
            self.sim_s = sim_s
            if rtf is not None:
                self.rtf = rtf
                return
            hist = self._clock_hist
            if hist and sim_s < hist[-1][0]:
                hist.clear()
            hist.append((sim_s, wall_s))
            while len(hist) > 2 and wall_s - hist[1][1] >= RTF_WINDOW_S:
                hist.popleft()
            (s0, w0), (s1, w1) = hist[0], hist[-1]
            self.rtf = (s1 - s0) / (w1 - w0) if w1 - w0 > 0.2 and s1 > s0 else (
                0.0 if w1 - w0 > 0.2 else self.rtf)

    # output -------------------------------------------------------------------------------

    def robots(self) -> list:
        """One dict per robot: pose (the latest poses) and belief / decision (its state)."""
        ids = set(self.states)
        poses = {r['id']: r for r in (self.poses or {}).get('robots', [])}
        ids |= set(poses)
        out = []
        for rid in sorted(ids):
            p = poses.get(rid, {})
            s = self.states.get(rid, {})
            out.append({'id': rid, 'x': p.get('x'), 'y': p.get('y'), 'yaw': p.get('yaw'),
                        'belief': s.get('belief'), 'decision': s.get('decision', UNDECIDED),
                        'decision_time': s.get('decision_time'), 'state_t': s.get('t'),
                        'own_observations': s.get('own_observations', 0),
                        'msgs_sent': s.get('msgs_sent', 0),
                        'msgs_received': s.get('msgs_received', 0),
                        'rgb': list(belief_rgb(s.get('belief')))})
        return out

    def _head(self) -> dict:
        decided = sum(1 for s in self.states.values() if s['decision'] != UNDECIDED)
        return {'mode': self.mode, 'sim_s': self.sim_s, 'rtf': self.rtf,
                'poses_t': (self.poses or {}).get('t'), 'robots': self.robots(),
                'decided': decided, 'result': self.result,
                'n_broadcasts': self.n_broadcasts, 'replay': self.replay}

    def snapshot(self) -> tuple:
        """(everything the page needs, the cursor for the next ``frame``)."""
        with self._lock:
            doc = self._head()
            doc.update({'type': 'snapshot', 'arena': self.arena,
                        'timeline': list(self.timeline), 'broadcasts': list(self.broadcasts)})
            return doc, self._cursor()

    def frame(self, cursor: tuple) -> tuple:
        """(what changed since ``cursor``, the next cursor); a full snapshot if the view was
        reset or the page fell too far behind."""
        with self._lock:
            n_tl, n_bc, arena_v = cursor
            if n_tl > len(self.timeline) or n_bc > self.n_broadcasts or \
                    self.n_broadcasts - n_bc > BROADCASTS_KEPT:
                doc = None
            else:
                doc = self._head()
                doc.update({'type': 'frame', 'timeline': self.timeline[n_tl:],
                            'broadcasts': list(self.broadcasts)[
                                len(self.broadcasts) - (self.n_broadcasts - n_bc):]})
                if arena_v != self.arena_version:
                    doc['arena'] = self.arena
                return doc, self._cursor()
        return self.snapshot()

    def _cursor(self) -> tuple:
        return (len(self.timeline), self.n_broadcasts, self.arena_version)


def _moved(a, b) -> bool:
    if a is None or b is None:
        return a is not b
    return abs(a - b) >= TIMELINE_MIN_STEP


class Replay:
    """Plays ``events`` [(t, event), ...] into a ``TrialView`` (mode 'replay')."""

    SPEEDS = (0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0)

    def __init__(self, events: list, speed: float = 1.0, playing: bool = True):
        self.events = sorted(events, key=lambda e: e[0])
        if not self.events:
            raise ValueError('the bag holds none of the topics the dashboard shows')
        self.t0 = self.events[0][0]
        self.t1 = self.events[-1][0]
        self.view = TrialView('replay')
        self.speed = self._check_speed(speed)
        self.playing = playing
        self._lock = threading.Lock()
        self._next = 0
        self.t = self.t0
        self._apply_until(self.t0)

    @staticmethod
    def _check_speed(speed) -> float:
        speed = float(speed)
        if not 0.01 <= speed <= 1000:
            raise ValueError(f'speed={speed} is out of range: must be in [0.01, 1000]')
        return speed

    def _apply_until(self, t: float) -> None:
        ev = self.events
        while self._next < len(ev) and ev[self._next][0] <= t:
            self.view.apply(ev[self._next][1])
            self._next += 1
        self.t = min(max(t, self.t0), self.t1)
        self.view.set_clock(self.t, 0.0, rtf=self.speed if self.playing else 0.0)
        self.view.replay = self.status()

    def status(self) -> dict:
        """Play state for the page's controls."""
        return {'t': self.t, 't0': self.t0, 't1': self.t1, 'speed': self.speed,
                'playing': self.playing}

    def advance(self, wall_dt: float) -> None:
        """Move the replay clock by ``wall_dt`` wall seconds (times the speed) when playing."""
        with self._lock:
            if self.playing:
                t = self.t + wall_dt * self.speed
                if t >= self.t1:
                    t, self.playing = self.t1, False
                self._apply_until(t)

    def seek(self, t: float) -> None:
        """Jump to trial time ``t`` (clamped to the bag's span)."""
        with self._lock:
            t = min(max(float(t), self.t0), self.t1)
            if t < self.t:
                self.view.reset()
                self._next = 0
            self._apply_until(t)

    def command(self, cmd: dict) -> None:
        """A control from the page: {'cmd': 'play' | 'pause' | 'speed' | 'seek', 'value': x}."""
        name = cmd.get('cmd')
        if name == 'play':
            with self._lock:
                if self.t >= self.t1:
                    self.view.reset()
                    self._next = 0
                    self._apply_until(self.t0)
                self.playing = True
                self._apply_until(self.t)
        elif name == 'pause':
            with self._lock:
                self.playing = False
                self._apply_until(self.t)
        elif name == 'speed':
            with self._lock:
                self.speed = self._check_speed(cmd.get('value'))
                self._apply_until(self.t)
        elif name == 'seek':
            self.seek(float(cmd.get('value')))
        else:
            raise ValueError(f'command {name!r} is not allowed: use play, pause, speed, seek')


def events_from_messages(messages, poses_topic: str = '/sim/poses') -> tuple:
    """[(t, event)] of (topic, t, msg) triples (e.g. from a bag), and how many did not fit."""
    out, bad = [], 0
    for topic, t, msg in messages:
        if topic in watched_topics(poses_topic) or _STATE_TOPIC.match(topic):
            try:
                ev = to_event(topic, msg)
            except ValueError:
                bad += 1
                continue
            if ev is not None:
                out.append((t, ev))
    return out, bad


# markers ------------------------------------------------------------------------------------

# visualization_msgs/Marker type and action codes
CUBE_LIST, LINE_STRIP, CYLINDER, ARROW, TEXT_VIEW_FACING = 6, 4, 3, 0, 9
ADD, DELETEALL = 0, 3
TILE_OFF_RGBA = (0.85, 0.85, 0.85, 1.0)
TILE_ON_RGBA = (1.0, 0.6, 0.1, 1.0)


def _rgba(rgb, a=1.0) -> tuple:
    return tuple(c / 255.0 for c in rgb) + (a,)


def arena_markers(arena: dict, frame_id: str = 'arena') -> list:
    """The tiles (a CUBE_LIST, vibrating ones orange) and the arena border (a LINE_STRIP)."""
    n, size = arena['tiles'], arena['size_m']
    tile = size / n
    points, colours = [], []
    for row in range(n):
        for col in range(n):
            # Arena.msg: (x, y) lies on (col, row) = (floor(x / tile), n - 1 - floor(y / tile))
            points.append((col * tile + tile / 2, (n - 1 - row) * tile + tile / 2, -0.001))
            colours.append(TILE_ON_RGBA if arena['vibrating'][row * n + col] else TILE_OFF_RGBA)
    c = size
    return [
        {'ns': 'tiles', 'id': 0, 'type': CUBE_LIST, 'frame_id': frame_id,
         'scale': (tile * 0.96, tile * 0.96, 0.002), 'rgba': (1.0, 1.0, 1.0, 1.0),
         'points': points, 'colors': colours},
        {'ns': 'border', 'id': 0, 'type': LINE_STRIP, 'frame_id': frame_id,
         'scale': (0.005, 0.0, 0.0), 'rgba': (0.1, 0.1, 0.1, 1.0),
         'points': [(0, 0, 0), (c, 0, 0), (c, c, 0), (0, c, 0), (0, 0, 0)], 'colors': []},
    ]


def robot_markers(robots: list, frame_id: str = 'arena') -> list:
    """Per robot with a pose: a disc in its belief colour, a heading arrow, and a label with
    its id and decision (? undecided, V vibrating, N non-vibrating). Starts with DELETEALL,
    so that a robot that lost its pose disappears."""
    out = [{'ns': 'robots', 'id': 0, 'type': CYLINDER, 'action': DELETEALL,
            'frame_id': frame_id}]
    for r in robots:
        if r['x'] is None or r['y'] is None:
            continue
        yaw = r['yaw'] or 0.0
        pose = (r['x'], r['y'], 0.02, yaw)
        label = {UNDECIDED: '?', 0: 'N', 1: 'V'}.get(r['decision'], '?')
        out += [
            {'ns': 'robots', 'id': r['id'], 'type': CYLINDER, 'frame_id': frame_id,
             'pose': pose, 'scale': (2 * ROBOT_RADIUS_M, 2 * ROBOT_RADIUS_M, 0.04),
             'rgba': _rgba(belief_rgb(r['belief']))},
            {'ns': 'headings', 'id': r['id'], 'type': ARROW, 'frame_id': frame_id,
             'pose': (r['x'], r['y'], 0.045, yaw), 'scale': (0.06, 0.012, 0.012),
             'rgba': (0.05, 0.05, 0.05, 1.0)},
            {'ns': 'labels', 'id': r['id'], 'type': TEXT_VIEW_FACING, 'frame_id': frame_id,
             'pose': (r['x'], r['y'], 0.09, 0.0), 'scale': (0.0, 0.0, 0.04),
             'rgba': (0.0, 0.0, 0.0, 1.0), 'text': f'{r["id"]} {label}'},
        ]
    return out
