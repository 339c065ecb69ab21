"""Tracking continuity: pose age, rejection of impossible jumps, and frame statistics.

``PoseTracker.update(t, measurements)`` takes one frame's measured robot poses (time ``t`` in s,
handed in: no clock is read here) and keeps, per robot, the last accepted pose and its time.

- A measurement is accepted when the distance from the last accepted pose is at most
  ``max_speed_mps * (t - t_last) + jump_tolerance_m``; otherwise it is rejected and counted
  (``rejected_jumps``): a misread marker elsewhere, a reflection, a detection error.
- Rejected measurements that agree with each other (each within the speed bound of the
  previous one) for ``reacquire_frames`` frames in a row move the track there: a robot carried by
  hand, or a wrong first fix, is re-acquired instead of being lost for good.
- A robot without a track gets a tentative one; it is reported only after
  ``confirm_frames`` reads in a row that agree (each within the speed bound of the one
  before). A single misread id, wherever it lands, therefore never becomes a reported pose.
- Every reported pose carries its ``stamp`` (the time of the frame it was measured in), its
  ``age_s`` (t minus that stamp) and ``detected``: True only when it was measured in the frame
  at ``t``; a pose carried over from an earlier frame is stale (``detected`` False) and says
  so. Poses older than ``max_age_s`` are not reported, but the last pose is kept for the jump
  check.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
import math
from typing import Iterable, Mapping

from .config import ArenaParams, TrackingParams
from .pose import tile_of


@dataclass(frozen=True)
class Measurement:
    """One robot's pose measured in one frame (arena m, rad)."""

    robot: int
    marker_id: int
    x: float
    y: float
    yaw: float


@dataclass(frozen=True)
class TrackedPose:
    """A robot's current pose estimate.

    ``stamp`` is the time of the frame it was measured in, ``age_s`` = now - stamp,
    ``detected`` whether it was measured in the latest frame (False: stale, carried over);
    ``column``/``row`` the tile under it (world.txt convention), ``on_arena`` False when
    (x, y) is off the tiles.
    """

    robot: int
    marker_id: int
    x: float
    y: float
    yaw: float
    stamp: float
    age_s: float
    detected: bool
    column: int
    row: int
    on_arena: bool


@dataclass
class _Track:
    meas: Measurement
    stamp: float
    cand: Measurement | None = None
    cand_stamp: float = 0.0
    cand_count: int = 0
    rejected: int = 0
    confirmed: bool = False
    reads: int = 1


def _dist(a: Measurement, b: Measurement) -> float:
    return math.hypot(a.x - b.x, a.y - b.y)


class PoseTracker:
    """Per-robot continuity over frames.

    Args:
        robots: robot numbers tracked (poses are reported in this order, ascending).
        params: the continuity settings; may be replaced at run time (``params`` attribute).
        arena: for the tile of each pose.
    """

    def __init__(self, robots: Iterable[int], params: TrackingParams,
                 arena: ArenaParams | None = None):
        self.robots = tuple(sorted(int(r) for r in robots))
        self.params = params
        self.arena = arena or ArenaParams()
        self._tracks: dict[int, _Track] = {}
        self.rejected_jumps = 0
        self.unconfirmed_restarts = 0
        self.stale_frames = 0
        self._t_last: float | None = None

    def rejected_of(self, robot: int) -> int:
        """Rejected measurements of one robot so far."""
        tr = self._tracks.get(robot)
        return 0 if tr is None else tr.rejected

    def reset(self) -> None:
        """Forget all tracks and counters."""
        self._tracks.clear()
        self.rejected_jumps = 0
        self.unconfirmed_restarts = 0
        self.stale_frames = 0
        self._t_last = None

    def _allowed(self, dt: float) -> float:
        p = self.params
        return p.max_speed_mps * max(dt, 0.0) + p.jump_tolerance_m

    def update(self, t: float, measurements: Mapping[int, Measurement]) -> list[TrackedPose]:
        """Feed one frame's measurements (robot -> Measurement) taken at time ``t`` (s).

        Returns the reportable poses (age <= max_age_s), ascending by robot number. A frame
        older than the previous one is ignored (counted in ``stale_frames``).
        """
        if self._t_last is not None and t < self._t_last:
            self.stale_frames += 1
            return self.poses(self._t_last, fresh=())
        self._t_last = t
        fresh = []
        for robot, m in measurements.items():
            if robot not in self.robots:
                continue
            if self._accept(robot, m, t):
                fresh.append(robot)
        return self.poses(t, fresh=fresh)

    def _accept(self, robot: int, m: Measurement, t: float) -> bool:
        tr = self._tracks.get(robot)
        need = self.params.confirm_frames
        if tr is None:
            tr = self._tracks[robot] = _Track(m, t, confirmed=need <= 1)
            return tr.confirmed
        if not tr.confirmed:
            # tentative: consecutive agreeing reads confirm it, a disagreeing one restarts it
            agree = _dist(m, tr.meas) <= self._allowed(t - tr.stamp)
            tr.reads = tr.reads + 1 if agree else 1
            tr.meas, tr.stamp = m, t
            tr.confirmed = tr.reads >= need
            if not agree:
                self.unconfirmed_restarts += 1
            return tr.confirmed
        if _dist(m, tr.meas) <= self._allowed(t - tr.stamp):
            tr.meas, tr.stamp = m, t
            tr.cand, tr.cand_count = None, 0
            return True
        # a jump: count it, and see whether it keeps agreeing with itself
        if tr.cand is not None and _dist(m, tr.cand) <= self._allowed(t - tr.cand_stamp):
            tr.cand_count += 1
        else:
            tr.cand_count = 1
        tr.cand, tr.cand_stamp = m, t
        if tr.cand_count >= self.params.reacquire_frames:
            tr.meas, tr.stamp = m, t
            tr.cand, tr.cand_count = None, 0
            return True
        tr.rejected += 1
        self.rejected_jumps += 1
        return False

    def poses(self, t: float, fresh: Iterable[int] = ()) -> list[TrackedPose]:
        """The reportable poses at time ``t``; ``fresh`` = robots measured at ``t``."""
        fresh = set(fresh)
        out = []
        for robot in self.robots:
            tr = self._tracks.get(robot)
            if tr is None or not tr.confirmed:
                continue
            age = max(t - tr.stamp, 0.0)
            if age > self.params.max_age_s:
                continue
            m = tr.meas
            col, row, inside = tile_of(m.x, m.y, self.arena.size_m, self.arena.tiles_per_side)
            out.append(TrackedPose(robot, m.marker_id, m.x, m.y, m.yaw, tr.stamp, age,
                                   robot in fresh, int(col), int(row), bool(inside)))
        return out

    def last_seen(self, robot: int) -> tuple[Measurement, float] | None:
        """(last accepted measurement, its time) of a robot (confirmed or tentative), or None
        if never seen."""
        tr = self._tracks.get(robot)
        return None if tr is None else (tr.meas, tr.stamp)


@dataclass
class TrackerStats:
    """Rates over a sliding time window, for diagnostics (times handed in, s).

    ``add(t, detected, expected, rejected)`` once per processed frame; ``frame_rate_hz`` and
    ``detection_rate`` (detected / expected robot markers) over the last ``window_s``.
    """

    window_s: float = 5.0
    frames: int = 0
    rejected_total: int = 0
    _hist: deque = field(default_factory=deque)

    def __post_init__(self) -> None:
        from .config import _check_range
        _check_range('window_s', self.window_s, 0.0, 1e6, lo_open=True)

    def add(self, t: float, detected: int, expected: int, rejected: int = 0) -> None:
        """Record one processed frame."""
        self.frames += 1
        self.rejected_total += int(rejected)
        self._hist.append((float(t), int(detected), int(expected)))
        while self._hist and self._hist[0][0] < t - self.window_s:
            self._hist.popleft()

    def frame_rate_hz(self) -> float:
        """Processed frames per second over the window (nan with fewer than 2 frames)."""
        if len(self._hist) < 2:
            return float('nan')
        span = self._hist[-1][0] - self._hist[0][0]
        return (len(self._hist) - 1) / span if span > 0 else float('nan')

    def detection_rate(self) -> float:
        """Detected / expected robot markers over the window (nan when none expected)."""
        exp = sum(h[2] for h in self._hist)
        return sum(h[1] for h in self._hist) / exp if exp else float('nan')


# diagnostic levels, equal to diagnostic_msgs/DiagnosticStatus OK, WARN, ERROR, STALE
LEVEL_OK, LEVEL_WARN, LEVEL_ERROR, LEVEL_STALE = 0, 1, 2, 3


def health(stats: TrackerStats, has_homography: bool, now: float, last_frame: float | None,
           stale_after_s: float = 2.0, min_detection_rate: float = 0.5) -> tuple[int, str]:
    """Diagnostic level and message of the tracker at time ``now`` (s).

    STALE without a frame for ``stale_after_s``; ERROR while no homography is known (no poses
    can be computed); WARN when fewer than ``min_detection_rate`` of the expected robot markers
    were found over the window; else OK.
    """
    if last_frame is None or now - last_frame > stale_after_s:
        return LEVEL_STALE, 'no frames'
    if not has_homography:
        return LEVEL_ERROR, 'corner markers not seen: no homography'
    rate = stats.detection_rate()
    if math.isfinite(rate) and rate < min_detection_rate:
        return LEVEL_WARN, f'low detection rate {rate:.2f}'
    return LEVEL_OK, 'tracking'
