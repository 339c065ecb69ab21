"""Duplicate filter by sequence number, the fifo3 receive queue, per-row message counts."""

from collections import deque

from hypothesis import given, settings
from hypothesis import strategies as hst
import numpy as np
import pytest

from swarm_robot.core.receive import count_messages, RxQueue, SeqFilter


def test_duplicate_counts_once():
    f = SeqFilter(2, 3)
    assert f.accept([0, 0, 1], [1, 1, 1], [5, 5, 5]).tolist() == [True, False, True]
    assert f.accept([0], [1], [5]).tolist() == [False]
    assert f.n_duplicates.tolist() == [2, 0]
    assert f.n_accepted.tolist() == [1, 1]


def test_senders_and_receivers_are_independent():
    f = SeqFilter(2, 3)
    assert f.accept([0, 0, 0, 1], [0, 1, 2, 0], [1, 1, 1, 1]).all()


def test_out_of_order_within_window_and_stale():
    f = SeqFilter(1, 1, window=8)
    ok = f.accept([0] * 6, [0] * 6, [10, 7, 9, 7, 2, 11])
    # 7 and 9 are late but new; 7 again is a duplicate; 2 is 8 behind 10: stale
    assert ok.tolist() == [True, True, True, False, False, True]
    assert f.n_duplicates[0] == 1 and f.n_stale[0] == 1


def test_modulus_wraps():
    f = SeqFilter(1, 1, window=16, modulus=256)
    assert f.accept([0, 0, 0, 0], [0] * 4, [254, 255, 0, 1]).all()
    assert f.accept([0, 0], [0, 0], [255, 256 + 1]).tolist() == [False, False]


def reference_filter(msgs, window):
    """Accept iff the seq was not accepted before and is less than ``window`` behind the max."""
    seen, best, out = {}, {}, []
    for r, s, q in msgs:
        key = (r, s)
        acc = seen.setdefault(key, set())
        top = best.get(key)
        ok = q not in acc and (top is None or q > top - window)
        if ok:
            acc.add(q)
            best[key] = q if top is None else max(top, q)
        out.append(ok)
    return out


@settings(max_examples=60, deadline=None)
@given(hst.lists(hst.tuples(hst.integers(0, 2), hst.integers(0, 1), hst.integers(0, 40)),
                 min_size=1, max_size=60),
       hst.integers(1, 10), hst.integers(1, 64))
def test_filter_matches_reference(msgs, batch, window):
    f = SeqFilter(3, 2, window=window)
    got = []
    for i in range(0, len(msgs), batch):
        part = np.array(msgs[i:i + batch])
        got.extend(f.accept(part[:, 0], part[:, 1], part[:, 2]).tolist())
    assert got == reference_filter(msgs, window)


def test_bad_sender():
    with pytest.raises(ValueError, match='sender id'):
        SeqFilter(1, 2).accept([0], [2], [1])


def test_fifo3_drops_when_full_and_reads_in_order():
    q = RxQueue(2, depth=3)
    dropped = q.push([0, 0, 0, 0, 0, 1], [1, 0, 1, 1, 0, 1])
    assert dropped.tolist() == [False, False, False, True, True, False]
    assert q.n_dropped.tolist() == [2, 0] and q.count.tolist() == [3, 1]
    got, v = q.pop([0, 1])
    assert got.tolist() == [True, True] and v.tolist() == [1, 1]
    got, v = q.pop([0, 1])
    assert got.tolist() == [True, False] and v.tolist() == [0, 0]
    # row 0 holds [1] after two reads: two free slots
    assert q.push([0, 0, 0], [0, 1, 0]).tolist() == [False, False, True]
    assert [q.pop([0])[1][0] for _ in range(3)] == [1, 0, 1]
    assert q.pop([0])[0].tolist() == [False]
    with pytest.raises(ValueError, match='must not repeat'):
        q.pop([0, 0])


@settings(max_examples=60, deadline=None)
@given(hst.lists(hst.one_of(
    hst.tuples(hst.just('push'), hst.lists(hst.tuples(hst.integers(0, 2), hst.integers(0, 1)),
                                           max_size=6)),
    hst.tuples(hst.just('pop'), hst.sets(hst.integers(0, 2), max_size=3))), max_size=30),
    hst.integers(1, 4))
def test_queue_matches_deques(ops, depth):
    q = RxQueue(3, depth)
    ref = [deque() for _ in range(3)]
    drops = [0, 0, 0]
    for op, arg in ops:
        if op == 'push':
            rows = [r for r, _ in arg]
            vals = [v for _, v in arg]
            exp = []
            for r, v in arg:
                if len(ref[r]) < depth:
                    ref[r].append(v)
                    exp.append(False)
                else:
                    drops[r] += 1
                    exp.append(True)
            assert q.push(rows, vals).tolist() == exp
        else:
            rows = sorted(arg)
            got, v = q.pop(rows)
            for r, g, val in zip(rows, got, v):
                assert g == bool(ref[r])
                if g:
                    assert val == ref[r].popleft()
    assert q.n_dropped.tolist() == drops
    assert q.count.tolist() == [len(d) for d in ref]


def test_count_messages():
    rows, ones, total = count_messages([4, 1, 4, 4, 1], [1, 0, 0, 1, 1])
    assert rows.tolist() == [1, 4] and ones.tolist() == [1, 2] and total.tolist() == [2, 3]
    e = count_messages([], [])
    assert all(a.size == 0 for a in e)
