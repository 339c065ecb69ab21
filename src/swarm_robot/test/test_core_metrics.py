"""Trial metrics and PSO costs, hand-computed for correct, wrong and undecided robots."""

import math

import numpy as np
import pytest

from swarm_robot.core.metrics import (
    correct_decision,
    particle_cost,
    robot_costs,
    trial_cost,
    trial_metrics,
)

T_END = 1200.0
NAN = math.nan


def test_correct_decision():
    assert correct_decision([0.44, 0.48, 0.52, 0.56]).tolist() == [0, 0, 1, 1]


def test_all_decided_fill_below_half():
    # f = 0.48: the right answer is 0, belief in it is p
    m = trial_metrics([0, 0, 1, 0, 0], [300.0, 410.0, 200.0, 380.0, 90.0],
                      [0.96, 0.97, 0.03, 0.99, 0.951], 0.48, T_END)
    assert m['decision_time'] == 410.0
    assert m['all_decided'] is True
    assert m['n_decided'] == 5 and m['n_correct'] == 4
    assert m['accuracy'] == pytest.approx((0.96 + 0.97 + 0.03 + 0.99 + 0.951) / 5)


def test_undecided_robot_gives_t_end_and_its_final_belief():
    # f = 0.56: the right answer is 1, belief in it is 1 - p
    m = trial_metrics([1, -1, 0], [500.0, NAN, 700.0], [0.02, NAN, 0.97], 0.56, T_END,
                      p_end=[0.01, 0.40, 0.90])
    assert m['decision_time'] == T_END and m['all_decided'] is False
    assert m['n_decided'] == 2 and m['n_correct'] == 1
    assert m['accuracy'] == pytest.approx(((1 - 0.02) + (1 - 0.40) + (1 - 0.97)) / 3)
    with pytest.raises(ValueError, match='p_end'):
        trial_metrics([1, -1], [5.0, NAN], [0.02, NAN], 0.56, T_END)


def test_accuracy_at_the_end_of_the_trial():
    m = trial_metrics([0, 0], [100.0, 200.0], [0.96, 0.97], 0.48, T_END,
                      p_end=[0.99, 0.98], accuracy_at='end')
    assert m['accuracy'] == pytest.approx(0.985)
    with pytest.raises(ValueError, match="accuracy_at='end' needs p_end"):
        trial_metrics([0], [1.0], [0.9], 0.48, T_END, accuracy_at='end')


def test_trials_on_a_leading_axis():
    d = np.array([[0, 0], [1, -1]])
    t = np.array([[10.0, 20.0], [30.0, NAN]])
    p = np.array([[0.96, 0.98], [0.04, 0.5]])
    m = trial_metrics(d, t, p, np.array([0.48, 0.52]), T_END)
    assert m['decision_time'].tolist() == [20.0, T_END]
    assert m['n_correct'].tolist() == [2, 1]
    np.testing.assert_allclose(m['accuracy'], [0.97, (0.96 + 0.5) / 2])


def test_robot_costs_hand_computed():
    # f* = 0.48 (right answer 0), T_end = 1200, eps_d = 5, eps_t = 0.04
    d = [0, 1, -1]
    t = [600.0, 300.0, NAN]
    alpha = [12.0, 14.0, 13.0]
    beta = [14.0, 12.0, 12.0]
    # correct: est 12/26, eps_f = 1 + |12/26 - 0.48| / 0.04 = 1.4615..., times 600/1200
    e0 = (1 + abs(12 / 26 - 0.48) / 0.04) * 0.5
    # wrong: est 14/26, eps_f = 2.4615..., times 5
    e1 = (1 + abs(14 / 26 - 0.48) / 0.04) * 5
    # undecided: est 13/25 = 0.52, eps_f = 1 + 0.04 / 0.04 = 2
    e2 = 2.0
    c = robot_costs(d, t, alpha, beta, 0.48, T_END)
    np.testing.assert_allclose(c, [e0, e1, e2], rtol=1e-12)
    assert c[0] == pytest.approx(0.7307692, rel=1e-6)
    assert c[1] == pytest.approx(12.3076923, rel=1e-6)
    assert trial_cost(d, t, alpha, beta, 0.48, T_END) == pytest.approx(e0 + e1 + e2)
    np.testing.assert_allclose(robot_costs(d, t, alpha, beta, 0.48, T_END, eps_d=2.0,
                                           eps_t=0.08)[1], (1 + abs(14 / 26 - 0.48) / 0.08) * 2)


def test_particle_cost():
    # mean 2, population std sqrt(2/3)
    assert particle_cost([1.0, 2.0, 3.0]) == pytest.approx(2 + 1.1 * math.sqrt(2 / 3))
    assert particle_cost([1.0, 2.0, 3.0], ddof=1) == pytest.approx(2 + 1.1)
