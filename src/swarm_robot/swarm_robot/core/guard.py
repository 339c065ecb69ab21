"""Checks of what a node receives against what can be true, and the count of what they reject.

Every input of a live trial comes from a process on the same DDS domain, and DDS here has no
authentication (docs/reliability.md): a message is checked before it reaches the core, and a
rejected one is counted by reason, never used. This module holds the checks that are logic,
not ROS:

- ``Rejections``: rejected messages counted by reason (a reason is a short snake_case name).
- ``ClockGuard``: sim time from /clock only forward, and only in steps the trial's sim can
  make; a single forged time far ahead (or a replayed old one) is ignored. A run of
  ``resync_after`` consistent times all far ahead of the accepted one is taken (the reader was
  stopped while the clock ran on), never a run back.
- ``state_problem``: the reason a RobotState cannot be true (a belief outside [0, 1], a
  decision without its time, counters or stamps that went back, a stamp ahead of the clock),
  or None. (The belief is not checked against I_0.5(alpha, beta): by Algorithm 1 it is
  recomputed at the robot's own samples only, while alpha and beta also count messages.)
"""

from __future__ import annotations

import math

MAX_CLOCK_JUMP_S = 30.0    # sim s one /clock message may move the time on (a 1.5 s stall at
                           # rtf 20); beyond: a candidate for resync only
CLOCK_RESYNC_AFTER = 3     # consistent far-ahead clock messages that re-anchor the time
# sim s a stamp may be ahead of the receiver's clock: a busy receiver's clock lags the sender's
# (at rtf 20, 0.25 s of wall time are 5 s), as much as one clock message may move it on
MAX_AHEAD_S = MAX_CLOCK_JUMP_S
# counters of a RobotState that never go back
MONOTONE_STATE_FIELDS = ('own_observations', 'own_positive', 'msgs_sent', 'msgs_received',
                         'msgs_dropped', 'msgs_duplicate', 'malformed_inputs',
                         'samples_missed', 'accel_chunks_lost', 'decision_changes')


class Rejections:
    """Rejected inputs counted by reason; ``total`` is their sum."""

    def __init__(self):
        self.by_reason: dict[str, int] = {}

    def add(self, reason: str, n: int = 1) -> None:
        self.by_reason[reason] = self.by_reason.get(reason, 0) + int(n)

    @property
    def total(self) -> int:
        return sum(self.by_reason.values())

    def items(self) -> list[tuple[str, int]]:
        """(reason, count) sorted by reason."""
        return sorted(self.by_reason.items())


class ClockGuard:
    """Which /clock times to take (sim s). ``accept(t)`` returns None to take ``t``, else the
    reason it is ignored: 'clock_not_finite', 'clock_back' (earlier than the accepted time) or
    'clock_jump' (more than ``max_jump_s`` ahead of it; ``resync_after`` such times in a row,
    each at most ``max_jump_s`` after the one before, are taken from the last of them on).

    A trial's clock starts at 0: the first time is judged against 0.
    """

    def __init__(self, max_jump_s: float = MAX_CLOCK_JUMP_S,
                 resync_after: int = CLOCK_RESYNC_AFTER):
        if not (max_jump_s > 0 and math.isfinite(max_jump_s)):
            raise ValueError(f'max_jump_s={max_jump_s} is out of range: must be > 0, finite')
        if resync_after < 1:
            raise ValueError(f'resync_after={resync_after} is out of range: must be >= 1')
        self.max_jump_s = float(max_jump_s)
        self.resync_after = int(resync_after)
        self.time = 0.0
        self._run: list[float] = []        # consecutive far-ahead times seen

    def accept(self, t: float) -> str | None:
        t = float(t)
        if not math.isfinite(t):
            return 'clock_not_finite'
        if t < self.time:
            return 'clock_back'
        if t - self.time <= self.max_jump_s:
            self.time = t
            self._run.clear()
            return None
        if self._run and not 0.0 <= t - self._run[-1] <= self.max_jump_s:
            self._run.clear()
        self._run.append(t)
        if len(self._run) >= self.resync_after:
            self.time = t
            self._run.clear()
            return None
        return 'clock_jump'


def state_problem(cur: dict, prev: dict | None, now: float) -> str | None:
    """Why the RobotState fields ``cur`` cannot follow ``prev`` (the last accepted state of the
    same robot, or None) at receiver sim time ``now``; None if they can.

    ``cur`` and ``prev`` hold 'stamp' (sim s), 'alpha', 'beta', 'belief', 'decision',
    'decision_time', 'belief_at_decision' and the counters of ``MONOTONE_STATE_FIELDS``.
    """
    stamp = cur['stamp']
    if not math.isfinite(stamp) or stamp > now + MAX_AHEAD_S:
        return 'state_stamp'
    a, b, p = cur['alpha'], cur['beta'], cur['belief']
    if not (math.isfinite(a) and math.isfinite(b) and a > 0 and b > 0 and 0 <= p <= 1):
        return 'state_values'
    d = cur['decision']
    if d not in (-1, 0, 1):
        return 'state_decision'
    if d != -1 and not (math.isfinite(cur['decision_time'])
                        and cur['decision_time'] <= stamp + 1e-6
                        and 0 <= cur['belief_at_decision'] <= 1):
        return 'state_decision'
    if prev is not None:
        if stamp < prev['stamp']:
            return 'state_order'
        if any(cur[k] < prev[k] for k in MONOTONE_STATE_FIELDS):
            return 'state_counters'
    return None
