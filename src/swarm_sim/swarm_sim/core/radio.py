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
the next step). The link model is the compiled ``kernels.radio_link`` / ``radio_send``, which
``Radio.broadcast`` runs for each sender and the batch engine's trial loop calls as well.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import ClassVar

import numpy as np

from swarm_robot.core import kernels as robot_kernels
from swarm_robot.core.jit import arg
from swarm_robot.core.params import DROP_PROB, ParamSpec, Validated
from swarm_sim.core import kernels


@dataclass(frozen=True)
class RadioParams(Validated):
    """Drop, range, burst and duplicate model of the swarm broadcast."""

    drop_prob: float = 0.0
    range_m: float = math.inf
    ge_mean_good_s: float = 30.0
    ge_mean_bad_s: float = 0.0
    ge_loss_bad: float = 1.0
    dup_prob: float = 0.0

    SPECS: ClassVar[dict[str, ParamSpec]] = {
        'drop_prob': DROP_PROB,
        'range_m': ParamSpec('float', 0.0, math.inf, lo_open=True, description='a receiver '
                             'farther than this always loses the message, m (inf = no limit)'),
        'ge_mean_good_s': ParamSpec('float', 1e-3, 1e9, description='Gilbert-Elliott bursts: '
                                    'mean time of a link in the good state, s'),
        'ge_mean_bad_s': ParamSpec('float', 0.0, 1e9, description='Gilbert-Elliott bursts: '
                                   'mean time of a link in the bad state, s (0 = no bursts)'),
        'ge_loss_bad': ParamSpec('float', 0.0, 1.0, description='loss probability in the bad '
                                 'state'),
        'dup_prob': ParamSpec('float', 0.0, 1.0, description='probability that a delivered '
                              'message arrives twice'),
    }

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
        self._rp = robot_kernels.radio_vector(params)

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
        """Offer one message from each row in ``senders`` (no repeats) to its trial's others.

        Runs the compiled ``kernels.radio_send`` (the batch engine's) for each sender.
        """
        R = self.n_robots
        senders = arg(np.asarray(senders, dtype=np.int64).reshape(-1))
        values = np.asarray(values)
        m = senders.size
        if m and (senders.min() < 0 or senders.max() >= self.sent.size):
            raise IndexError(f'sender rows out of range [0, {self.sent.size - 1}]')
        x, y = _c(x), _c(y)
        if x.shape != (self.sent.size,) or y.shape != x.shape:
            raise ValueError(f'x, y must hold one position per row ({self.sent.size})')
        cap = m * max(R - 1, 0)
        recv = np.empty(cap, dtype=np.int64)
        send = np.empty(cap, dtype=np.int64)
        vals = np.empty(cap, dtype=np.int64)
        dup = np.empty(cap, dtype=bool)
        if self.params.ideal or m == 0 or R < 2:
            buf, pos = _NO_BUF, _NO_POS
        else:
            self.streams.top_up(R - 1, senders)
            buf, pos = self.streams.arrays()
        nd = kernels.broadcast_rows(
            senders, arg(np.asarray(values, dtype=np.int64).reshape(-1)), float(now), R,
            self._rp, x, y, self.link_bad, self.link_time, self.sent, self.lost,
            self.received, self.duplicates, buf, pos, recv, send, vals, dup,
            np.empty(max(R, 1), dtype=np.int64), np.empty(max(R, 1), dtype=bool))
        return Delivery(recv[:nd], send[:nd], vals[:nd].astype(values.dtype, copy=False),
                        dup[:nd])


def _c(a) -> np.ndarray:
    return arg(a, np.float64)


_NO_BUF = np.zeros((1, 1))
_NO_POS = np.zeros(1, dtype=np.int64)
