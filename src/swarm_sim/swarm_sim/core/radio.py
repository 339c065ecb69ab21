"""Lossy broadcast radio between the robots of one trial (seeded, vectorised over trials).

A broadcast by a sender is offered to every other robot of its trial. Per directed link
(sender, receiver) one uniform from the sender's radio stream decides, in this order:

1. the Gilbert-Elliott channel state (optional, ``ge_mean_bad_s > 0``): a two-state
   continuous-time Markov chain per link, good -> bad at rate 1 / ``ge_mean_good_s``, bad -> good
   at rate 1 / ``ge_mean_bad_s``. The state is drawn at each transmission on the link given the
   state and time of its previous one (exact transition probabilities, so bursts do not depend on
   dt); a link's first transmission draws from the stationary law;
2. loss: probability ``drop_prob`` in the good state (or always, without bursts),
   ``ge_loss_bad`` in the bad state; a receiver farther than ``range_m`` always loses it;
3. duplicate: a delivered message is delivered twice with probability ``dup_prob``; the copy
   carries the same sequence number, so the receive side's filter discards it (the engine counts
   it and never integrates it).

The uniform is split by inverse transform (conditional rescaling), so one draw per link serves
all three. Each broadcast consumes exactly ``n_robots - 1`` uniforms of its sender's stream, in
receiver-robot order, whatever happens; an ideal radio (no loss, no bursts, no duplicates,
unlimited range) draws nothing. Latency is the caller's business (the batch engine delivers at
the next step).
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np


@dataclass(frozen=True)
class RadioParams:
    """Drop, range, burst and duplicate model of the swarm broadcast."""

    drop_prob: float = 0.0
    range_m: float = math.inf
    ge_mean_good_s: float = 30.0
    ge_mean_bad_s: float = 0.0
    ge_loss_bad: float = 1.0
    dup_prob: float = 0.0

    def __post_init__(self):
        for name in ('drop_prob', 'ge_loss_bad', 'dup_prob'):
            value = getattr(self, name)
            if not (0.0 <= value <= 1.0):
                raise ValueError(f'{name}={value} is out of range: must be in [0, 1]')
        if not (0.0 < self.range_m <= math.inf):
            raise ValueError(f'range_m={self.range_m} is out of range: must be in (0, inf]')
        if not (1e-3 <= self.ge_mean_good_s <= 1e9):
            raise ValueError(f'ge_mean_good_s={self.ge_mean_good_s} is out of range: must be '
                             'in [0.001, 1e9]')
        if not (0.0 <= self.ge_mean_bad_s <= 1e9):
            raise ValueError(f'ge_mean_bad_s={self.ge_mean_bad_s} is out of range: must be in '
                             '[0, 1e9] (0 = no bursts)')

    @property
    def bursty(self) -> bool:
        """Whether the Gilbert-Elliott channel is on."""
        return self.ge_mean_bad_s > 0.0

    @property
    def ideal(self) -> bool:
        """True when every message arrives exactly once."""
        return (self.drop_prob == 0.0 and not self.bursty and self.dup_prob == 0.0
                and self.range_m == math.inf)


@dataclass
class Delivery:
    """Messages that arrive: one entry per (receiver, sender) pair (duplicates flagged)."""

    receivers: np.ndarray
    senders: np.ndarray
    values: np.ndarray
    duplicated: np.ndarray


class Radio:
    """Per-link state and counters for ``n_trials x n_robots`` rows.

    Counters (per row): ``sent`` broadcasts, ``lost`` (offered copies that did not arrive, per
    sender), ``received`` (arrived, per receiver, without the duplicates), ``duplicates`` (extra
    copies, per receiver).
    """

    def __init__(self, params: RadioParams, n_trials: int, n_robots: int, streams=None):
        if not params.ideal and streams is None:
            raise ValueError('a lossy radio needs per-row streams')
        self.params = params
        self.n_trials = n_trials
        self.n_robots = n_robots
        self.streams = streams
        n = n_trials * n_robots
        self.link_bad = np.zeros((n, n_robots), dtype=bool)
        self.link_time = np.full((n, n_robots), -np.inf)
        self.sent = np.zeros(n, dtype=np.int64)
        self.lost = np.zeros(n, dtype=np.int64)
        self.received = np.zeros(n, dtype=np.int64)
        self.duplicates = np.zeros(n, dtype=np.int64)
        self._slots = np.arange(max(n_robots - 1, 0))
        # receiver robot of each slot, per sender robot: (R, R - 1)
        self._slot_robot = self._slots[None, :] + (
            self._slots[None, :] >= np.arange(n_robots)[:, None])

    def counts(self, rows: np.ndarray) -> dict:
        """Counters of ``rows`` (whole trials): sent, lost, received, duplicates per row."""
        sent = self.sent[rows]
        if self.params.ideal:
            per_trial = sent.reshape(-1, self.n_robots).sum(axis=1)
            received = np.repeat(per_trial, self.n_robots) - sent
            return dict(sent=sent, lost=np.zeros_like(sent), received=received,
                        duplicates=np.zeros_like(sent))
        return dict(sent=sent, lost=self.lost[rows], received=self.received[rows],
                    duplicates=self.duplicates[rows])

    def take_rows(self, rows: np.ndarray, n_trials: int, streams=None) -> None:
        """Keep only ``rows`` (whole trials, in order), in place."""
        for name in ('link_bad', 'link_time', 'sent', 'lost', 'received', 'duplicates'):
            setattr(self, name, getattr(self, name)[rows])
        self.n_trials = n_trials
        self.streams = streams

    def broadcast(self, senders: np.ndarray, values: np.ndarray, now: float, x: np.ndarray,
                  y: np.ndarray) -> Delivery:
        """Offer one message from each row in ``senders`` (no repeats) to its trial's others."""
        R = self.n_robots
        senders = np.asarray(senders, dtype=np.int64)
        values = np.asarray(values)
        m = senders.size
        self.sent[senders] += 1   # a row broadcasts at most once per call
        if m == 0 or R < 2:
            e = np.empty(0, dtype=np.int64)
            return Delivery(e, e, values[:0], np.empty(0, dtype=bool))
        ri = senders % R
        slot_robot = self._slot_robot[ri]                                 # (m, R-1)
        recv = (senders - ri)[:, None] + slot_robot
        p = self.params
        if p.ideal:
            # counters of an ideal radio follow from ``sent`` (see ``counts``)
            return Delivery(recv.ravel(), np.repeat(senders, R - 1),
                            np.repeat(values, R - 1), np.zeros(recv.size, dtype=bool))
        send = np.broadcast_to(senders[:, None], recv.shape)
        vals = np.broadcast_to(values[:, None], recv.shape)
        u = np.empty(recv.shape)
        for k in range(R - 1):
            u[:, k] = self.streams.uniform(senders)
        q = np.full(recv.shape, p.drop_prob)
        if p.bursty:
            lam = 1.0 / p.ge_mean_good_s
            mu = 1.0 / p.ge_mean_bad_s
            kappa = lam + mu
            pi_b = lam / kappa
            s_idx = senders[:, None]
            prev = self.link_bad[s_idx, slot_robot]
            decay = np.exp(-kappa * (now - self.link_time[s_idx, slot_robot]))
            p_b = np.where(prev, pi_b + (1.0 - pi_b) * decay, pi_b * (1.0 - decay))
            bad = u < p_b
            u = np.where(bad, _safe_div(u, p_b), _safe_div(u - p_b, 1.0 - p_b))
            self.link_bad[s_idx, slot_robot] = bad
            self.link_time[s_idx, slot_robot] = now
            q = np.where(bad, p.ge_loss_bad, q)
        ok = u >= q
        u = _safe_div(u - q, 1.0 - q)
        if p.range_m < math.inf:
            dx = x[recv] - x[send]
            dy = y[recv] - y[send]
            ok &= dx * dx + dy * dy <= p.range_m * p.range_m
        dup = ok & (u < p.dup_prob)
        n = self.sent.size
        self.lost[senders] += (R - 1) - ok.sum(axis=1)
        r_ok = recv[ok]
        self.received += np.bincount(r_ok, minlength=n)
        d = dup[ok]
        if d.any():
            self.duplicates += np.bincount(r_ok[d], minlength=n)
        return Delivery(r_ok, send[ok], vals[ok], d)


def _safe_div(a, b):
    """a / b, 0 where b == 0 (rescaling a uniform after a certain event)."""
    b = np.asarray(b, dtype=float)
    return np.divide(a, b, out=np.zeros(np.broadcast(a, b).shape), where=b > 0.0)
