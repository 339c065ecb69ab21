"""Random walk: run and turn distributions, collision avoidance, pause-sample-move, batching.

Expectations come from the walk's rules applied to what the outputs show (commands per step),
from the inverse transforms written out here, and from scipy's distributions.
"""

import math

import numpy as np
import pytest
from scipy import stats

from swarm_robot.core.params import WalkParams
from swarm_robot.core.rng import spawn_generators, Streams
from swarm_robot.core.walk import AVOID, FORWARD, PAUSE, run_duration_s, TURN, walk_step, WalkState

DT = 0.05
NO_WALL = np.inf


def tof_free(n):
    return np.full((n, 3), NO_WALL)


def first_uniforms(seed, k):
    """The first k uniforms row 0 of ``Streams.from_seed(seed, 1)`` hands out."""
    return spawn_generators(seed, 1)[0].random(k)


def clamped_cauchy(u, loc=7.565, scale=15.0, lo=1.0, hi=30.0):
    return min(max(loc + scale * math.tan(math.pi * (u - 0.5)), lo), hi)


# -- one robot, step by step ----------------------------------------------------------------

def test_first_run_and_turn_follow_the_stream():
    """Run 1 lasts D(u0), turn 1 is phi(u1) = pi (2 u1 - 1), run 2 lasts D(u2)."""
    p = WalkParams(tau_ms=1e6)                 # no sampling
    seed = 11
    u = first_uniforms(seed, 3)
    d0, phi, d1 = clamped_cauchy(u[0]), math.pi * (2 * u[1] - 1), clamped_cauchy(u[2])
    s = Streams.from_seed(seed, 1)
    st = WalkState.new(1, s, p)
    dist = angle = 0.0
    phase = 0
    for _ in range(int((d0 + d1 + 5) / DT)):
        o = walk_step(st, tof_free(1), DT, p, s)
        v, w = o.v[0], o.omega[0]
        assert v == 0 or w == 0
        if phase == 0 and w != 0:
            assert dist / p.speed_mps == pytest.approx(d0, abs=1e-9)
            phase, dist = 1, 0.0
        if phase == 1 and v > 0:
            assert angle == pytest.approx(phi, abs=1e-9)
            phase = 2
        dist += v * DT
        angle += w * DT
        if phase == 2 and st.mode[0] == TURN:
            assert dist / p.speed_mps == pytest.approx(d1, abs=1e-9)
            break
    assert phase == 2


def test_run_only_takes_whole_steps_it_needs():
    # D = 1 s exactly (gamma = 0): 20 steps of 50 ms at full speed, then the turn
    p = WalkParams(gamma0_ms=1000.0, gamma_ms=0.0, tau_ms=1e6)
    s = Streams.from_seed(0, 1)
    st = WalkState.new(1, s, p)
    vs = [walk_step(st, tof_free(1), DT, p, s).v[0] for _ in range(21)]
    # (the last of the 20 may be short of full speed by rounding of the summed dt)
    assert vs[:20] == pytest.approx([p.speed_mps] * 20, rel=1e-12) and vs[20] == 0.0


def test_wall_below_theta_c_turns_in_the_same_step():
    p = WalkParams(gamma0_ms=1e6, gamma_ms=0.0, run_max_s=1e5, tau_ms=1e6)
    for sensor in range(3):
        s = Streams.from_seed(5, 1)
        st = WalkState.new(1, s, p)
        for _ in range(3):
            assert walk_step(st, tof_free(1), DT, p, s).v[0] == p.speed_mps
        tof = tof_free(1)
        tof[0, sensor] = p.theta_c_mm          # equal: not below
        assert walk_step(st, tof, DT, p, s).v[0] == p.speed_mps
        tof[0, sensor] = p.theta_c_mm - 0.01
        o = walk_step(st, tof, DT, p, s)
        assert o.v[0] == 0.0 and o.omega[0] != 0.0 and st.mode[0] == AVOID
        assert st.n_avoid[0] == 1


def test_avoidance_angle_from_stream_and_run_continues():
    """The avoidance turn is phi(u1); afterwards the run goes on with the time it had left."""
    p = WalkParams(tau_ms=1e6)
    seed = 21
    u = first_uniforms(seed, 3)
    d0, phi = clamped_cauchy(u[0]), math.pi * (2 * u[1] - 1)
    s = Streams.from_seed(seed, 1)
    st = WalkState.new(1, s, p)
    dist = angle = 0.0
    wall_at = 10                                  # steps of driving before the wall
    turned = False
    for k in range(2000):
        tof = tof_free(1)
        if k == wall_at:
            tof[0, 0] = 10.0
        o = walk_step(st, tof, DT, p, s)
        if k >= wall_at and not turned:
            angle += o.omega[0] * DT
            if st.mode[0] == FORWARD:
                turned = True
                assert angle == pytest.approx(phi, abs=1e-9)
        dist += o.v[0] * DT
        if st.mode[0] == TURN:                   # the (interrupted) run is over
            break
    assert turned
    assert dist / p.speed_mps == pytest.approx(d0, abs=1e-9)


def test_walls_do_not_interrupt_a_turn():
    p = WalkParams(tau_ms=1e6)
    s = Streams.from_seed(8, 1)
    st = WalkState.new(1, s, p)
    tof = tof_free(1)
    tof[0, 1] = 1.0
    walk_step(st, tof, DT, p, s)                  # starts avoiding
    n = st.n_avoid[0]
    while st.mode[0] == AVOID:
        walk_step(st, tof, DT, p, s)              # the wall stays: no new turn meanwhile
        if st.mode[0] == AVOID:
            assert st.n_avoid[0] == n
    # back to FORWARD with the wall still there: a new avoidance turn at once
    walk_step(st, tof, DT, p, s)
    assert st.n_avoid[0] == n + 1


def sample_steps(p, steps, tof_fn=None, seed=3):
    s = Streams.from_seed(seed, 1)
    st = WalkState.new(1, s, p)
    starts, dones, vs, ws = [], [], [], []
    for k in range(steps):
        o = walk_step(st, tof_free(1) if tof_fn is None else tof_fn(k), DT, p, s)
        if o.sample_start[0]:
            starts.append(k)
            assert o.start_rows.tolist() == [0]
        if o.sample_done[0]:
            dones.append(k)
            assert o.done_rows.tolist() == [0]
        vs.append(o.v[0])
        ws.append(o.omega[0])
    return starts, dones, np.array(vs), np.array(ws)


def test_pause_sample_move_timing():
    # tau = 2.025 s: due once more than 2.025 s counted, i.e. after 41 steps of 50 ms; the
    # pause of 500 ms is 10 steps (start in the first, done in the last) and counts (the
    # paper's "every tau ms"): a sample starts every 41 steps
    starts, dones, vs, ws = sample_steps(WalkParams(), 200)
    assert starts == [41, 82, 123, 164]
    assert dones == [50, 91, 132, 173]
    for a, b in zip(starts, dones):
        assert (vs[a:b + 1] == 0).all() and (ws[a:b + 1] == 0).all()
    assert (np.abs(vs[51:82]) + np.abs(ws[51:82]) > 0).all()


def test_pause_outside_tau_timing():
    # pause_in_tau false (the authors' code): 41 counted steps after each pause
    starts, dones, vs, ws = sample_steps(WalkParams(pause_in_tau=False), 200)
    assert starts == [41, 92, 143, 194]
    assert dones == [50, 101, 152]
    for a, b in zip(starts, dones):
        assert (vs[a:b + 1] == 0).all() and (ws[a:b + 1] == 0).all()
    assert (np.abs(vs[51:92]) + np.abs(ws[51:92]) > 0).all()


def test_zero_pause_samples_on_the_spot():
    starts, dones, vs, _ = sample_steps(WalkParams(pause_ms=0.0, gamma0_ms=1e6, gamma_ms=0.0,
                                                   run_max_s=1e5), 200)
    # the sampling step itself is driven and counts: every 41 steps
    assert starts == dones == [41, 82, 123, 164]
    assert (vs == 0.05).all()


def test_pause_not_a_multiple_of_dt_lasts_whole_steps():
    starts, dones, _, _ = sample_steps(WalkParams(pause_ms=120.0), 60)   # ceil(0.12/0.05) = 3
    assert starts[0] == 41 and dones[0] == 43


@pytest.mark.parametrize('ca_in_tau', [False, True])
def test_collision_time_counts_towards_tau_only_with_ca_in_tau(ca_in_tau):
    p = WalkParams(gamma0_ms=1e6, gamma_ms=0.0, run_max_s=1e5, ca_in_tau=ca_in_tau)

    def wall_first(k):
        t = tof_free(1)
        if k == 0:
            t[0, 0] = 1.0
        return t
    starts, _, vs, ws = sample_steps(p, 120, wall_first)
    n_avoid = int(np.argmax(vs > 0))              # steps spent turning away from the wall
    assert n_avoid >= 1 and (ws[:n_avoid] != 0).all()
    assert starts[0] == (41 if ca_in_tau else 41 + n_avoid)


def counted_steps_check(p, steps, rows=40, wall_p=0.0, seed=4):
    """Every sample starts exactly when 41 counted steps (of 50 ms) have passed since the last.

    The mode a step was spent in: PAUSE if a sample starts in it, AVOID if an avoidance turn
    starts in it, else the mode the row was in when the step began. Driving always counts,
    a random-walk turn with turn_in_tau, an avoidance turn with ca_in_tau, a pause with
    pause_in_tau (its first step then starts the new count).
    """
    s = Streams(spawn_generators(seed, rows))
    st = WalkState.new(rows, s, p)
    rng = np.random.default_rng(seed)
    counted = np.zeros(rows, dtype=np.int64)
    counts_by_mode = np.array([True, p.turn_in_tau, p.ca_in_tau, p.pause_in_tau])
    checked = 0
    for _ in range(steps):
        tof = tof_free(rows)
        tof[rng.random(rows) < wall_p, 2] = 5.0
        n_av = st.n_avoid.copy()
        mode_before = st.mode.copy()
        o = walk_step(st, tof, DT, p, s)
        step_mode = mode_before.copy()
        step_mode[st.n_avoid > n_av] = AVOID
        step_mode[o.sample_start] = PAUSE
        for r in o.start_rows:
            assert counted[r] == 41, (r, counted[r])
            checked += 1
        counted += counts_by_mode[step_mode]
        counted[o.start_rows] = int(p.pause_in_tau)
        if p.tau_reset_on_turn:
            # the count restarts when a random-walk turn ends
            counted[(mode_before == TURN) & (st.mode == FORWARD)] = 0
    return checked


@pytest.mark.parametrize('turn_in_tau,ca_in_tau,reset', [
    (True, False, False), (False, False, False), (True, True, False), (False, True, True)])
@pytest.mark.parametrize('pause_in_tau', [False, True])
def test_tau_counts_the_right_time(turn_in_tau, ca_in_tau, reset, pause_in_tau):
    p = WalkParams(gamma0_ms=800.0, gamma_ms=600.0, run_min_s=0.2, pause_ms=300.0,
                   turn_in_tau=turn_in_tau, ca_in_tau=ca_in_tau, tau_reset_on_turn=reset,
                   pause_in_tau=pause_in_tau)
    assert counted_steps_check(p, 1500, wall_p=0.01) > 100


# -- distributions over many robots ---------------------------------------------------------

def simulate_runs_and_turns(p, rows, k_runs, seed, wall_p=0.0, n_avoid=0):
    """First k_runs run durations and turn angles of every row (sampling pauses on).

    Also returns the first ``n_avoid`` avoidance angles (walls hit with probability
    ``wall_p`` per row and step).
    """
    s = Streams(spawn_generators(seed, rows))
    st = WalkState.new(rows, s, p)
    rng = np.random.default_rng(seed + 1)
    dist = np.zeros(rows)
    ang = np.zeros(rows)
    avoid_ang = np.zeros(rows)
    runs = [[] for _ in range(rows)]
    turns = [[] for _ in range(rows)]
    avoid_turns = []
    for _ in range(100000):
        before = st.mode.copy()
        tof = tof_free(rows)
        if wall_p:
            tof[rng.random(rows) < wall_p, 0] = 1.0
        n_av = st.n_avoid.copy()
        o = walk_step(st, tof, DT, p, s)
        new_avoid = st.n_avoid > n_av             # (a short one may also end in this step)
        in_avoid = (st.mode == AVOID) | (before == AVOID) | new_avoid
        dist += o.v * DT
        ang[~in_avoid] += o.omega[~in_avoid] * DT
        avoid_ang[in_avoid] += o.omega[in_avoid] * DT
        for r in np.flatnonzero((before == FORWARD) & (st.mode == TURN)):
            runs[r].append(dist[r] / p.speed_mps)
            dist[r] = 0.0
        for r in np.flatnonzero((before == TURN) & (st.mode == FORWARD)):
            turns[r].append(ang[r])
            ang[r] = 0.0
        for r in np.flatnonzero(((before == AVOID) | new_avoid) & (st.mode == FORWARD)):
            avoid_turns.append(avoid_ang[r])
            avoid_ang[r] = 0.0
        if (min(len(x) for x in runs) >= k_runs and min(len(x) for x in turns) >= k_runs
                and len(avoid_turns) >= n_avoid):
            break
    run_d = np.array([x[:k_runs] for x in runs]).ravel()
    turn_a = np.array([x[:k_runs] for x in turns]).ravel()
    return run_d, turn_a, np.array(avoid_turns[:n_avoid])


@pytest.fixture(scope='module')
def paper_runs():
    return simulate_runs_and_turns(WalkParams(), rows=600, k_runs=4, seed=2024)


def cauchy_cdf(x, loc=7.565, scale=15.0):
    return 0.5 + np.arctan((np.asarray(x) - loc) / scale) / np.pi


def test_run_durations_clamped_cauchy(paper_runs):
    d, _, _ = paper_runs
    n = d.size
    # atoms of the clamp at 1 s and 30 s
    for value, mass in ((1.0, cauchy_cdf(1.0)), (30.0, 1.0 - cauchy_cdf(30.0))):
        k = np.sum(np.abs(d - value) < 1e-6)
        se = math.sqrt(mass * (1 - mass) / n)
        assert abs(k / n - mass) < 4 * se, (value, k / n, mass)
    # the continuous part: Cauchy conditioned on (1, 30)
    inner = d[(d > 1.0 + 1e-6) & (d < 30.0 - 1e-6)]
    lo, hi = cauchy_cdf(1.0), cauchy_cdf(30.0)
    res = stats.kstest(inner, lambda x: (cauchy_cdf(x) - lo) / (hi - lo))
    assert res.pvalue > 1e-3, res
    assert inner.size > 500


def test_turn_angles_uniform_and_balanced(paper_runs):
    _, a, _ = paper_runs
    res = stats.kstest(np.abs(a), stats.uniform(0, math.pi).cdf)
    assert res.pvalue > 1e-3, res
    assert (np.abs(a) <= math.pi + 1e-9).all()
    pos = np.mean(a > 0)
    assert abs(pos - 0.5) < 4 * math.sqrt(0.25 / a.size)


def test_avoidance_angles_uniform_and_balanced():
    p = WalkParams(gamma0_ms=1e6, gamma_ms=0.0, run_max_s=1e5)
    _, _, a = simulate_runs_and_turns(p, rows=200, k_runs=0, seed=5, wall_p=0.05, n_avoid=3000)
    assert a.size == 3000
    assert stats.kstest(np.abs(a), stats.uniform(0, math.pi).cdf).pvalue > 1e-3
    assert abs(np.mean(a > 0) - 0.5) < 4 * math.sqrt(0.25 / a.size)


@pytest.mark.parametrize('mode', ['clamp', 'abs', 'redraw'])
def test_run_duration_transform_laws(mode):
    p = WalkParams(run_clamp=mode)
    u = np.random.default_rng(17).random(20000)
    d = run_duration_s(u, p)
    loc, scale = p.gamma0_s, p.gamma_s
    if mode == 'abs':
        cdf = lambda x: stats.cauchy.cdf(x, loc, scale) - stats.cauchy.cdf(-x, loc, scale)  # noqa
        assert (d >= 0).all()
    elif mode == 'redraw':
        lo, hi = stats.cauchy.cdf([1.0, 30.0], loc, scale)
        cdf = lambda x: (stats.cauchy.cdf(x, loc, scale) - lo) / (hi - lo)  # noqa
        assert (d >= 1.0).all() and (d <= 30.0).all()
    else:
        d = d[(d > 1.0) & (d < 30.0)]
        lo, hi = stats.cauchy.cdf([1.0, 30.0], loc, scale)
        cdf = lambda x: (stats.cauchy.cdf(x, loc, scale) - lo) / (hi - lo)  # noqa
    assert stats.kstest(d, cdf).pvalue > 1e-3


def test_gamma_zero_gives_constant_runs():
    for mode in ('clamp', 'abs', 'redraw'):
        p = WalkParams(gamma0_ms=2000.0, gamma_ms=0.0, run_clamp=mode)
        np.testing.assert_array_equal(run_duration_s(np.array([0.0, 0.3, 0.99]), p), 2.0)


# -- vectorisation and state ----------------------------------------------------------------

def test_batch_equals_single_robot_calls():
    """1000 robots in one call give, element by element, what 1000 one-robot calls give."""
    n, steps, seed = 1000, 120, 77
    p = WalkParams(gamma0_ms=600.0, gamma_ms=800.0, run_min_s=0.1, tau_ms=700.0,
                   pause_ms=200.0, ca_in_tau=True)
    rng = np.random.default_rng(0)
    tofs = []
    for _ in range(steps):
        t = np.where(rng.random((n, 3)) < 0.02, rng.uniform(0, 100, (n, 3)), np.inf)
        tofs.append(t)
    big_s = Streams(spawn_generators(seed, n), buffer=32)
    big = WalkState.new(n, big_s, p)
    rec = []
    for t in tofs:
        o = walk_step(big, t, DT, p, big_s)
        rec.append((o.v.copy(), o.omega.copy(), o.sample_start.copy(), o.sample_done.copy()))
    gens = spawn_generators(seed, n)
    singles = []
    for i in range(n):
        s = Streams([gens[i]], buffer=32)
        singles.append((WalkState.new(1, s, p), s))
    for k, t in enumerate(tofs):
        outs = [walk_step(st, t[i:i + 1], DT, p, s) for i, (st, s) in enumerate(singles)]
        for j, name in enumerate(('v', 'omega', 'sample_start', 'sample_done')):
            single = np.array([getattr(o, name)[0] for o in outs])
            np.testing.assert_array_equal(rec[k][j], single, err_msg=f'{name} step {k}')
    for name in ('mode', 'time_left', 'tau_timer', 'turn_dir', 'n_runs', 'n_avoid',
                 'n_samples'):
        single = np.concatenate([getattr(st, name) for st, _ in singles])
        np.testing.assert_array_equal(getattr(big, name), single, err_msg=name)
    assert big.n_samples.sum() > 0 and big.n_avoid.sum() > 0 and big.n_runs.sum() > n


def test_changing_params_object_between_steps():
    p1 = WalkParams(tau_ms=1e6)
    p2 = WalkParams(tau_ms=1e6, speed_mps=0.1)
    s = Streams.from_seed(1, 2)
    st = WalkState.new(2, s, p1)
    assert walk_step(st, tof_free(2), DT, p1, s).v.tolist() == [0.05, 0.05]
    assert walk_step(st, tof_free(2), DT, p2, s).v.tolist() == [0.1, 0.1]


def test_bad_inputs():
    p = WalkParams()
    s = Streams.from_seed(1, 2)
    st = WalkState.new(2, s, p)
    with pytest.raises(ValueError, match='tof_mm'):
        walk_step(st, np.zeros((2, 2)), DT, p, s)
    with pytest.raises(ValueError, match='dt'):
        walk_step(st, tof_free(2), 0.0, p, s)
    with pytest.raises(ValueError, match='streams'):
        WalkState.new(3, s, p)


def test_output_unpacks_as_the_contract_tuple():
    p = WalkParams()
    s = Streams.from_seed(1, 2)
    st = WalkState.new(2, s, p)
    out = walk_step(st, tof_free(2), DT, p, s)
    v, omega, start, done = out
    assert v is out.v and omega is out.omega and start is out.sample_start
    assert done is out.sample_done and len(out) == 4 and out[1] is omega


@pytest.mark.parametrize('pause_ms', [0.0, 30.0, 280.0, 500.0])
def test_event_rows_match_masks(pause_ms):
    p = WalkParams(tau_ms=300.0, pause_ms=pause_ms, gamma0_ms=500.0, gamma_ms=300.0,
                   run_min_s=0.1, pause_in_tau=pause_ms < 300.0)
    n = 300
    s = Streams(spawn_generators(9, n))
    st = WalkState.new(n, s, p)
    rng = np.random.default_rng(2)
    seen = 0
    for _ in range(200):
        tof = np.where(rng.random((n, 3)) < 0.01, 1.0, np.inf)
        o = walk_step(st, tof, DT, p, s)
        np.testing.assert_array_equal(o.start_rows, np.flatnonzero(o.sample_start))
        np.testing.assert_array_equal(o.done_rows, np.flatnonzero(o.sample_done))
        seen += o.done_rows.size
    assert seen > 1000


def test_take_rows_mid_run_changes_nothing_for_them():
    p = WalkParams(gamma0_ms=600.0, gamma_ms=800.0, run_min_s=0.1, tau_ms=700.0)
    n = 60
    rng = np.random.default_rng(4)
    tofs = [np.where(rng.random((n, 3)) < 0.02, 10.0, np.inf) for _ in range(150)]
    s = Streams(spawn_generators(3, n), buffer=8)
    st = WalkState.new(n, s, p)
    for t in tofs[:50]:
        walk_step(st, t, DT, p, s)
    keep = np.array([41, 3, 17, 58, 0])
    s2, st2 = s.take(keep), st.take(keep)
    # the full batch goes on with fresh copies of the same generators
    s_ref = Streams(spawn_generators(3, n), buffer=8)
    ref = WalkState.new(n, s_ref, p)
    for t in tofs[:50]:
        walk_step(ref, t, DT, p, s_ref)
    for t in tofs[50:]:
        a = walk_step(ref, t, DT, p, s_ref)
        b = walk_step(st2, t[keep], DT, p, s2)
        np.testing.assert_array_equal(a.v[keep], b.v)
        np.testing.assert_array_equal(a.omega[keep], b.omega)
        np.testing.assert_array_equal(a.sample_done[keep], b.sample_done)
    np.testing.assert_array_equal(ref.n_samples[keep], st2.n_samples)
