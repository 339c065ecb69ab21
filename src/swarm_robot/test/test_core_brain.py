"""Belief updates, the decision rule of Algorithm 1 and the three message strategies."""

from math import exp

import numpy as np
import pytest
from scipy.stats import beta as beta_dist

from swarm_robot.core import brain
from swarm_robot.core.brain import BrainState, integrate, make_message, observe
from swarm_robot.core.params import DecisionParams, RobotConfig, StrategyParams
from swarm_robot.core.rng import spawn_generators, Streams


def config(strategy='none', theta_o=3, **decision):
    """A config whose belief and decision follow every update (own samples and messages);
    Algorithm 1's own-sample-only rule has its own tests."""
    decision.setdefault('decide_on_own_sample_only', False)
    return RobotConfig(decision=DecisionParams(theta_o=theta_o, **decision),
                       strategy=StrategyParams(strategy=strategy, eta=1000.0))


R0 = np.array([0])


# -- belief updates -------------------------------------------------------------------------

def test_new_state_is_the_prior():
    st = BrainState.new(4, DecisionParams(alpha0=2.0, beta0=3.0))
    assert (st.alpha == 2.0).all() and (st.beta == 3.0).all()
    assert (st.d_f == -1).all() and np.isnan(st.decision_time).all()
    assert st.p == pytest.approx(beta_dist.cdf(0.5, 2, 3))


def test_own_and_received_counts_are_kept_apart():
    cfg = config(theta_o=1000)
    st = BrainState.new(3, cfg.decision)
    observe(st, [0, 2], [1, 0], 1.0, cfg)
    observe(st, [0], [1], 2.0, cfg)
    integrate(st, [0, 1], [2, 0], [5, 3], 2.5, cfg)
    assert st.n_own.tolist() == [2, 0, 1]
    assert st.n_own_pos.tolist() == [2, 0, 0]
    assert st.n_recv.tolist() == [5, 3, 0]
    assert st.n_recv_pos.tolist() == [2, 0, 0]
    # alpha = 1 + own ones + received ones; beta = 1 + own zeros + received zeros
    assert st.alpha.tolist() == [5.0, 1.0, 1.0]
    assert st.beta.tolist() == [4.0, 4.0, 2.0]
    assert st.last_obs.tolist() == [1, -1, 0]
    np.testing.assert_allclose(st.p, beta_dist.cdf(0.5, [5, 1, 1], [4, 4, 2]), rtol=1e-12)


def test_bool_mask_rows_and_bad_observations():
    cfg = config(theta_o=1000)
    st = BrainState.new(3, cfg.decision)
    observe(st, np.array([True, False, True]), 1, 0.0, cfg)
    assert st.n_own.tolist() == [1, 0, 1]
    with pytest.raises(ValueError, match='0 and 1'):
        observe(st, [1], [2], 0.0, cfg)
    with pytest.raises(ValueError, match='ones <= total'):
        integrate(st, [1], [3], [2], 0.0, cfg)


# -- decision rule --------------------------------------------------------------------------

def convinced_of_zero(cfg, n=1):
    """Rows whose belief is far above p_c from received zeros, with no own observation yet."""
    st = BrainState.new(n, cfg.decision)
    integrate(st, np.arange(n), 0, 100, 0.0, cfg)
    # Beta(1, 101): p = 1 - 2^-101 > 0.95
    assert st.p[0] == pytest.approx(1 - 0.5 ** 101)
    return st


@pytest.mark.parametrize('strategy', ['none', 'positive', 'soft'])
def test_nothing_before_strictly_more_than_theta_o_own_observations(strategy):
    cfg = config(strategy, theta_o=3)
    st = convinced_of_zero(cfg)
    assert st.d_f[0] == -1           # no own observation: no decision however sure
    for k, t in enumerate([1.0, 2.0, 3.0]):
        assert observe(st, R0, [0], t, cfg).size == 0
        assert st.d_f[0] == -1, f'decided after {k + 1} observations (theta_o = 3)'
    changed = observe(st, R0, [0], 4.0, cfg)
    assert changed.tolist() == [0]
    assert st.d_f[0] == 0 and st.decision_time[0] == 4.0 and st.n_changes[0] == 1
    assert st.p_at_decision[0] == pytest.approx(beta_dist.cdf(0.5, 1, 105))
    assert st.first_decision_time[0] == 4.0 and st.prev_d_f[0] == -1


def test_decision_one_when_one_minus_p_exceeds_p_c():
    cfg = config('none', theta_o=0)
    st = BrainState.new(1, cfg.decision)
    # Beta(1 + k, 1): p = 2^-(k+1); 1 - p > 0.95 once p < 0.05, i.e. k + 1 >= 5
    for k in range(1, 4):
        observe(st, R0, [1], float(k), cfg)
        assert st.d_f[0] == -1, k
    observe(st, R0, [1], 4.0, cfg)
    assert st.p[0] == pytest.approx(1 / 32)
    assert st.d_f[0] == 1 and st.decision_time[0] == 4.0


def test_p_exactly_at_p_c_does_not_decide():
    # Beta(1, b): p = 1 - 2^-b. With p_c = 0.75: b = 2 gives p = 0.75 (not > p_c), b = 3 0.875
    cfg = config('none', theta_o=0, p_c=0.75)
    st = BrainState.new(1, cfg.decision)
    observe(st, R0, [0], 1.0, cfg)
    assert st.p[0] == 0.75 and st.d_f[0] == -1
    observe(st, R0, [0], 2.0, cfg)
    assert st.d_f[0] == 0


def test_received_messages_trigger_the_decision_when_asked():
    cfg = config('none', theta_o=3)
    st = BrainState.new(1, cfg.decision)
    for t in range(4):
        observe(st, R0, [t % 2], float(t), cfg)     # 2 ones, 2 zeros: p = 1/2
    assert st.d_f[0] == -1
    changed = integrate(st, R0, [0], [20], 9.0, cfg)
    assert changed.tolist() == [0] and st.d_f[0] == 0 and st.decision_time[0] == 9.0


def test_decide_on_own_sample_only_waits_for_the_next_sample():
    cfg = config('none', theta_o=3, decide_on_own_sample_only=True)
    st = BrainState.new(1, cfg.decision)
    for t in range(4):
        observe(st, R0, [t % 2], float(t), cfg)
    assert integrate(st, R0, [0], [20], 9.0, cfg).size == 0
    assert st.d_f[0] == -1
    # Algorithm 1: the message is in alpha, beta, but p is recomputed at the next own sample
    assert st.alpha[0] == 3.0 and st.beta[0] == 23.0 and st.p[0] == 0.5
    observe(st, R0, [1], 10.0, cfg)
    assert st.d_f[0] == 0 and st.decision_time[0] == 10.0
    assert st.p[0] == pytest.approx(beta_dist.cdf(0.5, 4, 23), rel=1e-12)


def test_paper_preset_decides_on_own_samples_only():
    from swarm_robot.core.params import preset
    cfg = preset('paper')
    assert cfg.decision.decide_on_own_sample_only
    st = BrainState.new(1, cfg.decision)
    integrate(st, R0, [0], [500], 1.0, cfg)
    assert st.d_f[0] == -1 and st.p[0] == 0.5


def test_theta_o_counts_received_when_asked():
    # 100 received messages alone exceed theta_o = 50 only when received ones count
    cfg = config('none', theta_o=50, theta_o_counts_received=True)
    st = convinced_of_zero(cfg)
    assert st.d_f[0] == 0 and st.n_own[0] == 0
    cfg2 = config('none', theta_o=50)
    st2 = convinced_of_zero(cfg2)
    assert st2.d_f[0] == -1
    assert observe(st2, R0, [0], 1.0, cfg2).size == 0
    # own + received, strictly more than theta_o: 49 received + 1 own = 50 is not enough
    cfg3 = config('none', theta_o=50, theta_o_counts_received=True)
    st3 = BrainState.new(1, cfg3.decision)
    integrate(st3, R0, [0], [49], 0.0, cfg3)
    assert observe(st3, R0, [0], 1.0, cfg3).size == 0
    assert observe(st3, R0, [0], 2.0, cfg3).tolist() == [0]


@pytest.mark.parametrize('strategy', ['none', 'positive'])
def test_none_and_positive_never_revise(strategy):
    cfg = config(strategy, theta_o=3)
    st = convinced_of_zero(cfg)
    for t in range(4):
        observe(st, R0, [0], float(t), cfg)
    assert st.d_f[0] == 0
    integrate(st, R0, [5000], [5000], 10.0, cfg)   # overwhelming evidence for 1
    for t in range(10):
        observe(st, R0, [1], 11.0 + t, cfg)
    assert 1.0 - st.p[0] > 0.95
    assert st.d_f[0] == 0 and st.n_changes[0] == 1 and st.decision_time[0] == 3.0


def test_soft_revises_when_p_crosses_back_and_records_each_change():
    cfg = config('soft', theta_o=3)
    st = convinced_of_zero(cfg)
    for t in range(4):
        observe(st, R0, [0], float(t), cfg)
    assert st.d_f[0] == 0 and st.decision_time[0] == 3.0
    # alpha = 1, beta = 105: received ones move p back; in the band it keeps d_f = 0
    changes = []
    one_minus_p_before = 0.0
    for t in range(200):
        c = integrate(st, R0, [1], [1], 10.0 + t, cfg)
        one_minus_p = 1.0 - beta_dist.cdf(0.5, st.alpha[0], st.beta[0])
        if c.size:
            changes.append((10.0 + t, int(st.prev_d_f[0]), int(st.d_f[0])))
            # the change comes with the first message for which 1 - p > p_c
            assert one_minus_p > 0.95 >= one_minus_p_before
        elif st.n_changes[0] == 1:
            assert st.d_f[0] == 0 and one_minus_p <= 0.95
        one_minus_p_before = one_minus_p
    assert len(changes) == 1
    t_change, old, new = changes[0]
    assert (old, new) == (0, 1)
    assert st.n_changes[0] == 2 and st.decision_time[0] == t_change
    assert st.first_decision_time[0] == 3.0
    # and back again when the evidence turns: a third change
    integrate(st, R0, [0], [1000], 500.0, cfg)
    assert st.d_f[0] == 0 and st.n_changes[0] == 3 and st.prev_d_f[0] == 1


def test_soft_revises_false_makes_soft_final():
    cfg = config('soft', theta_o=3, soft_revises=False)
    st = convinced_of_zero(cfg)
    for t in range(4):
        observe(st, R0, [0], float(t), cfg)
    integrate(st, R0, [5000], [5000], 10.0, cfg)
    assert st.d_f[0] == 0 and st.n_changes[0] == 1


def test_per_row_times():
    cfg = config('none', theta_o=0)
    st = BrainState.new(3, cfg.decision)
    integrate(st, [0, 1, 2], [0, 0, 0], [10, 10, 10], 0.0, cfg)
    ch = observe(st, [0, 2], [0, 0], np.array([5.0, 7.0]), cfg)
    assert ch.tolist() == [0, 2]
    assert st.decision_time[[0, 2]].tolist() == [5.0, 7.0]


# -- messages -------------------------------------------------------------------------------

def one_stream(seed=7):
    return Streams.from_seed(seed, 1)


def test_none_broadcasts_the_observation():
    cfg = config('none', theta_o=0)
    st = convinced_of_zero(cfg)
    observe(st, R0, [0], 1.0, cfg)
    assert st.d_f[0] == 0
    assert make_message(st, R0, [1], cfg, one_stream()).tolist() == [1]


def test_positive_broadcasts_d_f_from_the_first_message_after_deciding():
    cfg = config('positive', theta_o=3)
    st = convinced_of_zero(cfg)
    s = one_stream()
    for t in range(3):
        observe(st, R0, [1], float(t), cfg)
        assert st.d_f[0] == -1
        assert make_message(st, R0, [1], cfg, s).tolist() == [1]   # undecided: O
    # 4th observation is a 1, yet Beta(5, 101) still gives p > p_c: decide 0 ...
    observe(st, R0, [1], 3.0, cfg)
    assert st.d_f[0] == 0
    # ... and the message right after that observation is already d_f, not O
    assert make_message(st, R0, [1], cfg, s).tolist() == [0]


def test_every_strategy_draws_one_uniform_per_row():
    rows = np.array([0, 2])
    for strategy in ('none', 'positive', 'soft'):
        cfg = config(strategy, theta_o=1000)
        st = BrainState.new(3, cfg.decision)
        s = Streams.from_seed(3, 3)
        ref = Streams.from_seed(3, 3)
        make_message(st, rows, [0, 1], cfg, s)
        ref.uniform(rows)
        np.testing.assert_array_equal(s.uniform(), ref.uniform())


# hand-computed soft feedback: I_0.5 for integer counts from the binomial tail,
# Var = ab / ((a+b)^2 (a+b+1)), delta = exp(-eta Var) (1/2 - p)^2
SOFT_CASES = [
    # alpha, beta, O, eta, p, var
    (3, 1, 0, 10.0, 1 / 8, 3 / 80),
    (3, 1, 1, 10.0, 1 / 8, 3 / 80),
    (1, 3, 0, 10.0, 7 / 8, 3 / 80),
    (1, 3, 1, 40.0, 7 / 8, 3 / 80),
    (5, 1, 1, 20.0, 1 / 32, 5 / 252),
    (2, 2, 0, 1.0, 1 / 2, 1 / 20),
    (2, 3, 0, 5.0, 11 / 16, 1 / 25),
]


def hand_probability(p, var, obs, eta, k=2):
    delta = exp(-eta * var) * abs(0.5 - p) ** k
    return delta * (1 - p) + (1 - delta) * obs


@pytest.mark.parametrize('a,b,obs,eta,p,var', SOFT_CASES)
def test_soft_probability_hand_cases(a, b, obs, eta, p, var):
    expected = hand_probability(p, var, obs, eta)
    assert brain.soft_probability(a, b, obs, eta, 2.0) == pytest.approx(expected, rel=1e-12)
    assert brain.soft_delta(a, b, eta, 2.0) == pytest.approx(
        exp(-eta * var) * (0.5 - p) ** 2, rel=1e-12)


def test_soft_exponent_k():
    # (3, 1): p = 1/8, Var = 3/80; k = 3 and k = 1
    for k in (1.0, 3.0):
        d = exp(-10.0 * 3 / 80) * (3 / 8) ** k
        assert brain.soft_delta(3, 1, 10.0, k) == pytest.approx(d, rel=1e-12)


def test_soft_delta_hand_number():
    # Beta(3, 1), eta = 10: exp(-0.375) = 0.68728928, times (3/8)^2 = 0.140625: 0.09665006
    assert brain.soft_delta(3, 1, 10.0) == pytest.approx(0.09665006, rel=1e-7)
    assert brain.soft_probability(3, 1, 0, 10.0) == pytest.approx(0.09665006 * 7 / 8, rel=1e-7)
    assert brain.soft_probability(3, 1, 1, 10.0) == pytest.approx(1 - 0.09665006 / 8, rel=1e-7)


@pytest.mark.parametrize('a,b,obs,eta,p,var', [SOFT_CASES[0], SOFT_CASES[3], SOFT_CASES[6]])
def test_soft_messages_empirical_frequency(a, b, obs, eta, p, var):
    """10^5 draws (1000 rows x 100 messages): frequency within 4 standard errors."""
    q = hand_probability(p, var, obs, eta)
    n_rows, n_calls = 1000, 100
    cfg = RobotConfig(decision=DecisionParams(theta_o=10**6),
                      strategy=StrategyParams(strategy='soft', eta=eta, k=2.0))
    st = BrainState.new(n_rows, cfg.decision)
    st.alpha[:] = a
    st.beta[:] = b
    st.p[:] = p
    s = Streams(spawn_generators(12345, n_rows), buffer=128)
    rows = np.arange(n_rows)
    obs_arr = np.full(n_rows, obs, dtype=np.int8)
    ones = sum(int(make_message(st, rows, obs_arr, cfg, s).sum()) for _ in range(n_calls))
    n = n_rows * n_calls
    se = np.sqrt(q * (1 - q) / n)
    assert abs(ones / n - q) < 4 * se, (ones / n, q, se)


def test_soft_delta_in_zero_quarter():
    rng = np.random.default_rng(0)
    a = rng.integers(1, 3000, 20000).astype(float)
    b = rng.integers(1, 3000, 20000).astype(float)
    eta = rng.choice([0.0, 1.0, 100.0, 1000.0, 1e5], 20000)
    d = brain.soft_delta(a, b, eta, 2.0)
    assert (d >= 0).all() and (d <= 0.25).all()
    # the bound is reached as p -> 0 or 1 with eta Var -> 0
    assert brain.soft_delta(1, 60, 0.0) == pytest.approx(0.25, abs=1e-12)
    prob = brain.soft_probability(a, b, rng.integers(0, 2, 20000), eta)
    assert (prob >= 0).all() and (prob <= 1).all()


# -- vectorisation --------------------------------------------------------------------------

def test_batch_equals_single_robot_calls():
    """1000 robots in one state give, element by element, what 1000 one-row states give."""
    n, steps, seed = 1000, 30, 99
    cfg = RobotConfig(decision=DecisionParams(theta_o=5),
                      strategy=StrategyParams(strategy='soft', eta=50.0))
    rng = np.random.default_rng(1)
    plan = []
    for t in range(steps):
        sel = np.flatnonzero(rng.random(n) < 0.5)
        obs = rng.integers(0, 2, sel.size).astype(np.int8)
        rsel = np.flatnonzero(rng.random(n) < 0.5)
        tot = rng.integers(0, 4, rsel.size)
        ones = rng.binomial(tot, 0.3)
        plan.append((sel, obs, rsel, ones, tot))

    big = BrainState.new(n, cfg.decision)
    big_s = Streams(spawn_generators(seed, n), buffer=16)
    big_msgs, big_changes = [], []
    for t, (sel, obs, rsel, ones, tot) in enumerate(plan):
        big_changes.append(set(observe(big, sel, obs, float(t), cfg).tolist()))
        big_msgs.append(make_message(big, sel, obs, cfg, big_s))
        big_changes[-1] |= set(integrate(big, rsel, ones, tot, t + 0.5, cfg).tolist())

    gens = spawn_generators(seed, n)
    singles = [BrainState.new(1, cfg.decision) for _ in range(n)]
    streams = [Streams([g], buffer=16) for g in gens]
    for t, (sel, obs, rsel, ones, tot) in enumerate(plan):
        changed = set()
        msgs = []
        for i, o in zip(sel, obs):
            if observe(singles[i], R0, [o], float(t), cfg).size:
                changed.add(int(i))
            msgs.append(int(make_message(singles[i], R0, [o], cfg, streams[i])[0]))
        assert msgs == big_msgs[t].tolist(), t
        for i, k1, k in zip(rsel, ones, tot):
            if integrate(singles[i], R0, [k1], [k], t + 0.5, cfg).size:
                changed.add(int(i))
        assert changed == big_changes[t], t
    for name in ('alpha', 'beta', 'n_own', 'n_recv', 'n_own_pos', 'n_recv_pos', 'p', 'd_f',
                 'decision_time', 'p_at_decision', 'n_changes', 'last_obs', 'prev_d_f'):
        single = np.concatenate([getattr(s, name) for s in singles])
        np.testing.assert_array_equal(getattr(big, name), single, err_msg=name)
    assert (big.d_f >= 0).any()   # the plan did reach decisions


def test_belief_is_exact_after_every_update():
    cfg = config('soft', theta_o=1000)
    st = BrainState.new(4, cfg.decision)
    integrate(st, [0, 1, 3], [3, 0, 7], [5, 9, 7], 1.0, cfg)
    np.testing.assert_allclose(st.p[[3, 0]], beta_dist.cdf(0.5, [8, 4], [1, 3]), rtol=1e-12)
    integrate(st, [1, 2], [1, 1], [1, 2], 2.0, cfg)
    observe(st, [2, 3], [0, 1], 2.0, cfg)
    np.testing.assert_allclose(st.p, beta_dist.cdf(0.5, st.alpha, st.beta), rtol=1e-12)
    # the soft message uses the current p
    integrate(st, [2], [0], [30], 3.0, cfg)
    q = hand_probability(beta_dist.cdf(0.5, st.alpha[2], st.beta[2]),
                         beta_dist.var(st.alpha[2], st.beta[2]), 1, 1000.0)
    u = Streams.from_seed(4, 4).uniform(np.array([2]))[0]
    assert make_message(st, [2], [1], cfg, Streams.from_seed(4, 4))[0] == int(u < q)


def test_non_integer_prior():
    cfg = RobotConfig(decision=DecisionParams(theta_o=0, alpha0=0.5, beta0=0.5,
                                              decide_on_own_sample_only=False),
                      strategy=StrategyParams(strategy='none'))
    st = BrainState.new(2, cfg.decision)
    observe(st, [0, 1], [1, 0], 1.0, cfg)
    integrate(st, [0], [2], [3], 2.0, cfg)
    np.testing.assert_allclose(st.p, beta_dist.cdf(0.5, [3.5, 0.5], [1.5, 1.5]), rtol=1e-12)


def test_decision_right_after_theta_o_uses_messages_integrated_before():
    cfg = config('none', theta_o=2)
    st = BrainState.new(1, cfg.decision)
    observe(st, R0, [1], 0.0, cfg)
    observe(st, R0, [1], 1.0, cfg)
    integrate(st, R0, [0], [60], 2.0, cfg)    # count 2 is not > 2: p may be deferred
    assert st.d_f[0] == -1
    observe(st, R0, [1], 3.0, cfg)            # Beta(4, 61): p > 0.95
    assert st.d_f[0] == 0 and st.p_at_decision[0] == pytest.approx(beta_dist.cdf(0.5, 4, 61))


def test_take_rows():
    cfg = config('soft', theta_o=0)
    st = BrainState.new(5, cfg.decision)
    integrate(st, np.arange(5), [0, 1, 2, 3, 4], [4, 4, 4, 4, 4], 1.0, cfg)
    sub = st.take([4, 1])
    assert sub.n == 2 and sub.alpha.tolist() == [5.0, 2.0] and sub.beta.tolist() == [1.0, 4.0]
    observe(sub, [0], [1], 2.0, cfg)
    assert st.n_own[4] == 0 and sub.n_own[0] == 1          # a copy
