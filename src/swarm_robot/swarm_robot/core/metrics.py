"""Trial metrics and the PSO cost, one implementation for the batch engine and a live trial.

Arrays are over robots on the last axis; any leading axes (e.g. trials) are kept, so
``trial_metrics`` on (T, R) arrays returns (T,) arrays. ``fill`` broadcasts against the leading
axes (a scalar, or one value per trial).

- The correct decision is 1 ("most tiles vibrate") when fill >= 0.5, else 0.
- Decision time of a trial: when the last robot makes its final decision (its latest
  ``decision_time``); ``t_end`` if any robot never decides.
- Accuracy: mean over robots of the belief in the correct answer (p if fill < 0.5, else
  1 - p), taken at each robot's decision (``accuracy_at='decision'``, undecided robots at
  t_end), or for every robot at the end of the trial (``accuracy_at='end'``: the paper averages
  the robots' beliefs at the swarm's decision time, which is when the trial ends).
- PSO cost per robot (PAPER.md "Parameter optimisation"): eps_f = 1 + |alpha/(alpha+beta) - f|
  / eps_t; eps = eps_f t / T_end if correct, eps_f eps_d if wrong, eps_f if undecided.
"""

from __future__ import annotations

import numpy as np


def correct_decision(fill) -> np.ndarray:
    """The right answer for fill ratio(s) ``fill``: 1 if fill >= 0.5 else 0 (int8)."""
    return (np.asarray(fill, dtype=np.float64) >= 0.5).astype(np.int8)


def _scalarise(d: dict) -> dict:
    out = {}
    for k, v in d.items():
        v = np.asarray(v)
        if v.ndim == 0:
            v = v.item()
        out[k] = v
    return out


def trial_metrics(final_decision, decision_time, p_at_decision, fill, t_end,
                  p_end=None, accuracy_at: str = 'decision') -> dict:
    """Decision time, accuracy and counts of one trial (or of each trial on leading axes).

    Args:
        final_decision: d_f per robot (-1 undecided, 0, 1), shape (..., R).
        decision_time: time of each robot's final (latest) decision; ignored where undecided.
        p_at_decision: belief p at that decision.
        fill: the true fill ratio, scalar or shape (...,).
        t_end: the trial's end time T_end (s).
        p_end: belief p of each robot at t_end. Needed for undecided robots (unless their
            ``p_at_decision`` already holds it) and for ``accuracy_at='end'``.
        accuracy_at: 'decision' (default) or 'end'.

    Returns a dict with decision_time, accuracy, n_decided, n_correct, all_decided (scalars for
    one trial, arrays over the leading axes otherwise).
    """
    d = np.asarray(final_decision)
    t = np.asarray(decision_time, dtype=np.float64)
    p_dec = np.asarray(p_at_decision, dtype=np.float64)
    if not (d.shape == t.shape == p_dec.shape) or d.ndim == 0:
        raise ValueError('final_decision, decision_time, p_at_decision must share a shape '
                         '(..., robots)')
    decided = d >= 0
    all_decided = decided.all(axis=-1)
    last = np.max(np.where(decided, t, -np.inf), axis=-1)
    t_dec = np.where(all_decided, last, float(t_end))
    correct = correct_decision(fill)[..., None]
    if accuracy_at == 'decision':
        pb = p_dec
        if p_end is not None:
            pb = np.where(decided, p_dec, np.asarray(p_end, dtype=np.float64))
        elif np.isnan(np.where(decided, 0.0, p_dec)).any():
            raise ValueError('p_end is needed: some robots are undecided and their '
                             'p_at_decision is nan')
    elif accuracy_at == 'end':
        if p_end is None:
            raise ValueError("accuracy_at='end' needs p_end")
        pb = np.broadcast_to(np.asarray(p_end, dtype=np.float64), d.shape)
    else:
        raise ValueError(f"accuracy_at={accuracy_at!r} is not allowed: must be one of "
                         "'decision', 'end'")
    belief_right = np.where(correct == 1, 1.0 - pb, pb)
    return _scalarise({
        'decision_time': t_dec,
        'accuracy': belief_right.mean(axis=-1),
        'n_decided': decided.sum(axis=-1),
        'n_correct': (d == correct).sum(axis=-1),
        'all_decided': all_decided,
    })


def robot_costs(final_decision, decision_time, alpha, beta, fill, t_end,
                eps_d: float = 5.0, eps_t: float = 0.04) -> np.ndarray:
    """eps_i per robot (shape (..., R)) of the paper's PSO cost."""
    d = np.asarray(final_decision)
    t = np.asarray(decision_time, dtype=np.float64)
    alpha = np.asarray(alpha, dtype=np.float64)
    beta = np.asarray(beta, dtype=np.float64)
    f = np.asarray(fill, dtype=np.float64)[..., None]
    eps_f = 1.0 + np.abs(alpha / (alpha + beta) - f) / eps_t
    correct = correct_decision(fill)[..., None]
    return np.where(d < 0, eps_f,
                    np.where(d == correct, eps_f * np.where(d < 0, 0.0, t) / t_end,
                             eps_f * eps_d))


def trial_cost(final_decision, decision_time, alpha, beta, fill, t_end,
               eps_d: float = 5.0, eps_t: float = 0.04):
    """c_j = sum over robots of eps_i (shape (...,))."""
    c = robot_costs(final_decision, decision_time, alpha, beta, fill, t_end, eps_d, eps_t)
    c = c.sum(axis=-1)
    return c.item() if np.ndim(c) == 0 else c


def particle_cost(trial_costs, std_weight: float = 1.1, ddof: int = 0) -> float:
    """C = mean(c_1..c_Ne) + 1.1 std(c_1..c_Ne) over re-evaluations (last axis).

    The paper does not say which standard deviation; ``ddof=0`` (population) by default.
    """
    c = np.asarray(trial_costs, dtype=np.float64)
    out = c.mean(axis=-1) + std_weight * c.std(axis=-1, ddof=ddof)
    return out.item() if np.ndim(out) == 0 else out
