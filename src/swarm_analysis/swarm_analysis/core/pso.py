"""Noise-resistant PSO of the paper (and the authors' variant), CMA-ES on the same budget.

PSO (PAPER.md "Parameter optimisation"), per iteration k:

1. every particle i is evaluated ``evals`` times (trials on fresh random patterns of the same
   fill); the ``rugbotsim`` variant then evaluates the best ``extra_share`` of the particles
   ``extra_evals`` times more (ranked by the cost of the first evaluations, ties by index);
2. cost C_i = mean(c) + ``std_weight`` std(c) over the particle's evaluations (population std,
   ``swarm_robot.core.metrics.particle_cost``); c_j is the trial cost of PAPER.md;
3. personal bests (C_i < C*_i) and the global best (lowest C_i of the iteration if below C*,
   first index on ties) are updated with the costs just measured (no re-evaluation of old
   bests: the paper's and the authors' scheme);
4. r1, r2 ~ U(0, 1) per particle and dimension; v <- w_k v + c_p r1 (p_best - x)
   + c_g r2 (g_best - x); x <- x + v;
5. bounds: x is clipped to [lower, upper] per dimension; the velocity is kept (the authors'
   code does the same: ``np.clip(position, ...)`` after the move).

Integer dimensions (theta_o): positions stay continuous; a particle's evaluated value is
``numpy.rint`` of its coordinate (round half to even), so the position can drift by less than
one count per iteration and still matter later. Reported positions are the rounded ones.

Variants (``PSO_VARIANTS``, search spaces ``SPACES``):

- ``paper``: w = 0.75 constant, c_p = c_g = 1.5, 30 particles, 50 iterations, 16 evaluations,
  cost mean + 1.1 std; bounds gamma0 [2000, 15000], gamma [0, 15000], tau [1000, 3000] ms,
  theta_c [50, 100] mm, theta_o [50, 200]; P0 = (2000, 5000, 2000, 60, 50); the others
  uniform in the bounds; initial velocities 0 (the paper does not say; the authors' code: 0).
- ``rugbotsim`` (the authors' ``python/optimization.py`` and ``PSO.py``): w falling linearly
  1 -> 0.4 over the iterations (``numpy.linspace``), c1 = c2 = 0.75, 25 particles, 50
  iterations, 10 evaluations each, 10 more for the best 20 % (int(25 * 0.2) = 5 particles),
  fitness mean + std; bounds [0, 20000], [0, 20000], [1000, 6000] ms, [50, 150] mm,
  [0, 500]; P0 = (7500, 15000, 2000, 50, 320); the patterns of evaluation j are shared by all
  particles of an iteration (their world seed depends on iteration and re-evaluation only),
  here ``common_patterns`` (the same trial index, hence also the same start poses).

Trial indices: ``trial_index(k, i, j)`` = (k P + i) S + j with S = evals + extra_evals
(fresh patterns per particle), or k S + j with ``common_patterns``. One seed thus fixes every
trial of a run, and a resumed run evaluates exactly the trials an uninterrupted one would.
A run may be resumed with more iterations than it was started with (the checkpoint's
signature leaves the iteration count out); with the paper's constant inertia that equals a
run started with the larger count, while the rugbotsim schedule (linear in the planned
count) then follows the new count from the resumed iteration on.

Randomness: initial positions, r1 and r2 come from ``numpy.random.default_rng(
SeedSequence(seed, spawn_key=(OPT_KEY, 0)))``; the simulation trials from ``seed`` through
the batch engine. CMA-ES (``cma`` 4.x) samples from a Generator of the same kind
(spawn key (OPT_KEY, 1)) through its ``randn`` option; ``seed=nan`` keeps it off numpy's
global state.

CMA-ES on the same budget (``CMAParams``): population = particles, generations = iterations,
each candidate evaluated budget / (particles x iterations) times with the same cost; search
in the unit cube (bounds [0, 1] per normalised dimension, cma's ``BoundTransform``), start at
P0 with sigma0 = 0.3; all of cma's stopping rules off, so it runs every generation. It reports
the best evaluated candidate (as PSO's global best) and its final mean (``xfavorite``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
import math
import os
from pathlib import Path
import pickle
import time
from typing import Callable, Sequence

import numpy as np

from swarm_analysis.core import experiments as ex
from swarm_analysis.core.executors import evaluate
from swarm_robot.core.metrics import particle_cost
from swarm_robot.core.params import config_from_dict, save_config

OPT_KEY = 2 ** 31 - 7          # spawn-key component of the optimisers' own generators
PSO_PARAMS = ex.PSO_PARAMS
PAPER_P_STAR = {'gamma0_ms': 7565.0, 'gamma_ms': 15000.0, 'tau_ms': 2025.0,
                'theta_c_mm': 50.0, 'theta_o': 85}


@dataclass(frozen=True)
class SearchSpace:
    """Names, bounds, integer dimensions and the start particle P0 of a search."""

    names: tuple
    lower: tuple
    upper: tuple
    integer: tuple
    start: tuple

    def __post_init__(self):
        d = len(self.names)
        for name in ('lower', 'upper', 'integer', 'start'):
            if len(getattr(self, name)) != d:
                raise ValueError(f'{name} has {len(getattr(self, name))} entries for {d} names')
        for n, lo, hi, s in zip(self.names, self.lower, self.upper, self.start):
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise ValueError(f'bounds of {n}=[{lo}, {hi}] are not allowed: need lower < '
                                 'upper, finite')
            if not (lo <= s <= hi):
                raise ValueError(f'start {n}={s} is out of range: must be in [{lo}, {hi}]')

    @property
    def dim(self) -> int:
        """Number of dimensions."""
        return len(self.names)

    @property
    def lo(self) -> np.ndarray:
        """Lower bounds as an array."""
        return np.asarray(self.lower, dtype=float)

    @property
    def hi(self) -> np.ndarray:
        """Upper bounds as an array."""
        return np.asarray(self.upper, dtype=float)

    def clip(self, x: np.ndarray) -> np.ndarray:
        """``x`` clipped to the bounds (any leading axes)."""
        return np.clip(x, self.lo, self.hi)

    def rounded(self, x: np.ndarray) -> np.ndarray:
        """``x`` with the integer dimensions rounded (numpy.rint, half to even)."""
        x = np.array(x, dtype=float)
        m = np.asarray(self.integer, dtype=bool)
        x[..., m] = np.rint(x[..., m])
        return x

    def params(self, x) -> dict:
        """The parameter dict of one position (integer dimensions rounded to int)."""
        x = self.rounded(self.clip(np.asarray(x, dtype=float)))
        return {n: (int(v) if i else float(v))
                for n, v, i in zip(self.names, x.tolist(), self.integer)}

    def to_unit(self, x) -> np.ndarray:
        """Position -> unit cube."""
        return (np.asarray(x, dtype=float) - self.lo) / (self.hi - self.lo)

    def from_unit(self, u) -> np.ndarray:
        """Unit cube -> position."""
        return self.lo + np.asarray(u, dtype=float) * (self.hi - self.lo)


SPACES = {
    'paper': SearchSpace(PSO_PARAMS, (2000.0, 0.0, 1000.0, 50.0, 50.0),
                         (15000.0, 15000.0, 3000.0, 100.0, 200.0),
                         (False, False, False, False, True),
                         (2000.0, 5000.0, 2000.0, 60.0, 50.0)),
    'rugbotsim': SearchSpace(PSO_PARAMS, (0.0, 0.0, 1000.0, 50.0, 0.0),
                             (20000.0, 20000.0, 6000.0, 150.0, 500.0),
                             (False, False, False, False, True),
                             (7500.0, 15000.0, 2000.0, 50.0, 320.0)),
}


@dataclass(frozen=True)
class PSOParams:
    """Swarm size, budget, weights and cost of a PSO run (see module doc)."""

    particles: int = 30
    iterations: int = 50
    evals: int = 16
    extra_evals: int = 0
    extra_share: float = 0.0
    w_start: float = 0.75
    w_end: float = 0.75
    c_p: float = 1.5
    c_g: float = 1.5
    std_weight: float = 1.1
    common_patterns: bool = False

    def __post_init__(self):
        for name, lo, hi in (('particles', 1, 10**5), ('iterations', 1, 10**5),
                             ('evals', 1, 10**5), ('extra_evals', 0, 10**5)):
            v = getattr(self, name)
            if int(v) != v or not (lo <= v <= hi):
                raise ValueError(f'{name}={v} is out of range: must be an integer in '
                                 f'[{lo}, {hi}]')
        for name, lo, hi in (('extra_share', 0.0, 1.0), ('w_start', 0.0, 2.0),
                             ('w_end', 0.0, 2.0), ('c_p', 0.0, 10.0), ('c_g', 0.0, 10.0),
                             ('std_weight', 0.0, 100.0)):
            v = getattr(self, name)
            if not (lo <= v <= hi):
                raise ValueError(f'{name}={v} is out of range: must be in [{lo}, {hi}]')

    @property
    def n_extra_particles(self) -> int:
        """How many particles get the extra evaluations: int(particles x extra_share)."""
        return int(self.particles * self.extra_share) if self.extra_evals else 0

    @property
    def slots(self) -> int:
        """Trial slots per particle per iteration (evals + extra_evals)."""
        return self.evals + self.extra_evals

    @property
    def trials_per_iteration(self) -> int:
        """Simulated trials per iteration."""
        return self.particles * self.evals + self.n_extra_particles * self.extra_evals

    def inertia(self, k: int) -> float:
        """w of iteration k: linear from w_start (k = 0) to w_end (last iteration)."""
        if self.iterations == 1:
            return float(self.w_start)
        return float(np.linspace(self.w_start, self.w_end, self.iterations)[k])

    def trial_index(self, k: int, particle, slot) -> np.ndarray:
        """Trial indices of (iteration k, particle i, evaluation slot j) (module doc)."""
        particle = np.asarray(particle, dtype=np.int64)
        slot = np.asarray(slot, dtype=np.int64)
        if self.common_patterns:
            return k * self.slots + slot + 0 * particle
        return (k * self.particles + particle) * self.slots + slot


PSO_VARIANTS = {
    'paper': PSOParams(),
    'rugbotsim': PSOParams(particles=25, iterations=50, evals=10, extra_evals=10,
                           extra_share=0.2, w_start=1.0, w_end=0.4, c_p=0.75, c_g=0.75,
                           std_weight=1.0, common_patterns=True),
}


def opt_rng(seed: int, which: int) -> np.random.Generator:
    """The optimiser's own Generator (0: PSO, 1: CMA-ES) of run ``seed``."""
    return np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(OPT_KEY, which)))


# The objective: objective(X (m, D), iteration, particles (m,), slots (s,)) -> costs (m, s)
Objective = Callable[[np.ndarray, int, np.ndarray, np.ndarray], np.ndarray]


@dataclass
class IterationLog:
    """What one iteration evaluated and what the bests became."""

    iteration: int
    positions: np.ndarray      # (P, D) evaluated, integer dims rounded
    costs: np.ndarray          # (P,) C_i
    cost_mean: np.ndarray
    cost_std: np.ndarray
    n_evals: np.ndarray
    pbest_costs: np.ndarray    # after the update; nan where not applicable
    gbest_cost: float
    gbest_position: np.ndarray
    inertia: float = math.nan

    def rows(self, names: Sequence[str]) -> list:
        """Tidy rows, one per particle."""
        out = []
        for i in range(self.positions.shape[0]):
            row = {'iteration': self.iteration, 'particle': i}
            row.update({n: float(v) for n, v in zip(names, self.positions[i])})
            row.update(cost=float(self.costs[i]), cost_mean=float(self.cost_mean[i]),
                       cost_std=float(self.cost_std[i]), n_evals=int(self.n_evals[i]),
                       pbest_cost=float(self.pbest_costs[i]), gbest_cost=float(self.gbest_cost),
                       inertia=float(self.inertia))
            out.append(row)
        return out


def particle_costs(c_lists, std_weight: float = 1.1) -> np.ndarray:
    """C_i = mean(c) + std_weight std(c) (population std) of each particle's trial costs.

    ``c_lists`` may be ragged (particles with extra evaluations have more).
    """
    return np.array([particle_cost(c, std_weight) for c in c_lists], dtype=float)


def _aggregate(c_lists, std_weight: float):
    C = particle_costs(c_lists, std_weight)
    mean = np.array([float(np.mean(c)) for c in c_lists])
    std = np.array([float(np.std(c)) for c in c_lists])
    n = np.array([len(c) for c in c_lists])
    return C, mean, std, n


@dataclass
class PSOState:
    """Everything a PSO run needs to go on (pickled into the checkpoint)."""

    iteration: int
    x: np.ndarray
    v: np.ndarray
    pbest_x: np.ndarray
    pbest_c: np.ndarray
    gbest_x: np.ndarray
    gbest_c: float
    rng: np.random.Generator


class PSO:
    """The paper's noise-resistant PSO (and the rugbotsim variant) over a ``SearchSpace``."""

    kind = 'pso'

    def __init__(self, space: SearchSpace, params: PSOParams, seed: int):
        self.space, self.params, self.seed = space, params, int(seed)
        rng = opt_rng(seed, 0)
        P, D = params.particles, space.dim
        x = rng.uniform(space.lo, space.hi, size=(P, D))
        x[0] = np.asarray(space.start, dtype=float)
        self.state = PSOState(0, x, np.zeros((P, D)), x.copy(), np.full(P, np.inf),
                              x[0].copy(), math.inf, rng)

    @property
    def done(self) -> bool:
        """Whether every iteration has run."""
        return self.state.iteration >= self.params.iterations

    def step(self, objective: Objective) -> IterationLog:
        """One iteration: evaluate, update the bests, move (module doc)."""
        st, p, sp = self.state, self.params, self.space
        k = st.iteration
        P = p.particles
        X = sp.rounded(st.x)
        ids = np.arange(P)
        c = np.asarray(objective(X, k, ids, np.arange(p.evals)), dtype=float)
        c_lists = [list(c[i]) for i in range(P)]
        n_top = p.n_extra_particles
        if n_top:
            first = particle_costs(c, p.std_weight)
            top = np.argsort(first, kind='stable')[:n_top]
            c2 = np.asarray(objective(X[top], k, top, np.arange(p.evals, p.slots)), dtype=float)
            for row, i in enumerate(top.tolist()):
                c_lists[i].extend(c2[row].tolist())
        C, mean, std, n = _aggregate(c_lists, p.std_weight)
        better = C < st.pbest_c
        st.pbest_c = np.where(better, C, st.pbest_c)
        st.pbest_x[better] = st.x[better]
        i = int(np.argmin(C))
        if C[i] < st.gbest_c:
            st.gbest_c, st.gbest_x = float(C[i]), st.x[i].copy()
        w = p.inertia(k)
        r = st.rng.random((2, P, sp.dim))
        st.v = w * st.v + p.c_p * r[0] * (st.pbest_x - st.x) + p.c_g * r[1] * (st.gbest_x - st.x)
        st.x = sp.clip(st.x + st.v)
        st.iteration = k + 1
        return IterationLog(k, X, C, mean, std, n, st.pbest_c.copy(), st.gbest_c,
                            sp.rounded(st.gbest_x), w)

    def best(self) -> tuple:
        """(position with integer dims rounded, cost) of the global best."""
        return self.space.rounded(self.state.gbest_x), self.state.gbest_c


@dataclass(frozen=True)
class CMAParams:
    """CMA-ES on the budget of a PSO run: popsize x iterations x evals trials."""

    popsize: int = 30
    iterations: int = 50
    evals: int = 16
    sigma0: float = 0.3
    std_weight: float = 1.1

    def __post_init__(self):
        for name in ('popsize', 'iterations', 'evals'):
            v = getattr(self, name)
            if int(v) != v or v < 1:
                raise ValueError(f'{name}={v} is out of range: must be an integer >= 1')
        if not (0.0 < self.sigma0 <= 1.0):
            raise ValueError(f'sigma0={self.sigma0} is out of range: must be in (0, 1]')

    @classmethod
    def same_budget(cls, p: PSOParams, sigma0: float = 0.3) -> 'CMAParams':
        """popsize = particles, generations = iterations, evals = PSO trials / popsize."""
        evals = max(1, int(round(p.trials_per_iteration / p.particles)))
        return cls(p.particles, p.iterations, evals, sigma0, p.std_weight)

    @property
    def trials_per_iteration(self) -> int:
        """Simulated trials per generation."""
        return self.popsize * self.evals

    def trial_index(self, k: int, particle, slot) -> np.ndarray:
        """(k popsize + candidate) evals + slot: fresh patterns for every candidate."""
        return (k * self.popsize + np.asarray(particle, dtype=np.int64)) * self.evals \
            + np.asarray(slot, dtype=np.int64)


class _Randn:
    """cma's ``randn(lam, N)`` from a numpy Generator (picklable, unlike a lambda)."""

    def __init__(self, rng: np.random.Generator):
        self.rng = rng

    def __call__(self, *shape):
        return self.rng.standard_normal(shape)


class CMAES:
    """CMA-ES (``cma``) in the unit cube of a ``SearchSpace`` (module doc)."""

    kind = 'cmaes'

    def __init__(self, space: SearchSpace, params: CMAParams, seed: int):
        import cma

        self.space, self.params, self.seed = space, params, int(seed)
        self.randn = _Randn(opt_rng(seed, 1))
        D = space.dim
        opts = {'bounds': [0.0, 1.0], 'popsize': params.popsize, 'seed': np.nan,
                'randn': self.randn, 'verbose': -9, 'verb_disp': 0, 'verb_log': 0,
                'maxiter': params.iterations + 1, 'tolfun': 0.0, 'tolx': 0.0,
                'tolfunhist': 0.0, 'tolflatfitness': math.inf, 'tolstagnation': math.inf,
                'tolconditioncov': math.inf, 'CMA_diagonal': False}
        x0 = np.clip(space.to_unit(space.start), 0.0, 1.0)
        self.es = cma.CMAEvolutionStrategy(x0.tolist(), params.sigma0, opts)
        if D != len(x0):  # pragma: no cover - guarded by SearchSpace
            raise ValueError('dimension mismatch')
        self.iteration = 0
        self.best_x = np.asarray(space.start, dtype=float)
        self.best_c = math.inf

    @property
    def done(self) -> bool:
        """Whether every generation has run."""
        return self.iteration >= self.params.iterations

    def step(self, objective: Objective) -> IterationLog:
        """One generation: ask, evaluate every candidate ``evals`` times, tell."""
        p, sp = self.params, self.space
        k = self.iteration
        U = np.asarray(self.es.ask(), dtype=float)
        X = sp.rounded(sp.clip(sp.from_unit(np.clip(U, 0.0, 1.0))))
        ids = np.arange(p.popsize)
        c = np.asarray(objective(X, k, ids, np.arange(p.evals)), dtype=float)
        C, mean, std, n = _aggregate([list(ci) for ci in c], p.std_weight)
        self.es.tell(list(U), C.tolist())
        i = int(np.argmin(C))
        if C[i] < self.best_c:
            self.best_c, self.best_x = float(C[i]), X[i].copy()
        self.iteration = k + 1
        return IterationLog(k, X, C, mean, std, n, np.full(p.popsize, np.nan), self.best_c,
                            self.best_x.copy(), float(self.es.sigma))

    def best(self) -> tuple:
        """(best evaluated position, its cost)."""
        return self.best_x.copy(), self.best_c

    def mean_position(self) -> np.ndarray:
        """The distribution mean (cma's ``xfavorite``) as a position, rounded."""
        u = np.clip(np.asarray(self.es.result.xfavorite, dtype=float), 0.0, 1.0)
        return self.space.rounded(self.space.clip(self.space.from_unit(u)))


# checkpoints ---------------------------------------------------------------------------------

CHECKPOINT = 'checkpoint.pkl'


@dataclass
class Checkpoint:
    """Optimiser object, its iteration logs and the run signature (for ``--resume``)."""

    signature: dict
    optimiser: object
    logs: list = field(default_factory=list)
    extra: dict = field(default_factory=dict)


def save_checkpoint(ck: Checkpoint, folder: str | Path) -> Path:
    """Pickle ``ck`` to ``folder/checkpoint.pkl`` atomically."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / CHECKPOINT
    tmp = folder / (CHECKPOINT + '.tmp')
    with open(tmp, 'wb') as fh:
        pickle.dump(ck, fh, protocol=pickle.HIGHEST_PROTOCOL)
    os.replace(tmp, path)
    return path


def load_checkpoint(folder: str | Path, signature: dict) -> Checkpoint:
    """The checkpoint of ``folder``; ValueError if it was made with other settings."""
    path = Path(folder) / CHECKPOINT
    if not path.exists():
        raise FileNotFoundError(f'{path}: no checkpoint to resume from')
    with open(path, 'rb') as fh:
        ck = pickle.load(fh)
    diff = sorted(k for k in set(signature) | set(ck.signature)
                  if ex.json_text(signature.get(k)) != ex.json_text(ck.signature.get(k)))
    if diff:
        detail = ', '.join(f'{k}: checkpoint {ck.signature.get(k)!r} vs now {signature.get(k)!r}'
                           for k in diff)
        raise ValueError(f'{path} was made with other settings ({detail}); run without '
                         '--resume or with the same options')
    return ck


def run_optimiser(opt, objective: Objective, folder: str | Path | None = None,
                  signature: dict | None = None, resume: bool = False,
                  on_iteration: Callable | None = None, extra_state: Callable | None = None):
    """Run ``opt`` (PSO or CMAES, or a loaded Checkpoint) to the end, checkpointing after every
    iteration.

    With ``resume`` the optimiser, its logs and ``extra`` (what ``extra_state()`` returned at
    the last checkpoint) come from ``folder``'s checkpoint. ``on_iteration(log)`` is called
    after each iteration. Returns the Checkpoint (optimiser, logs, extra).
    """
    signature = signature or {}
    if isinstance(opt, Checkpoint):
        ck = opt
    elif resume:
        ck = load_checkpoint(folder, signature)
    else:
        ck = Checkpoint(signature, opt)
    while not ck.optimiser.done:
        log = ck.optimiser.step(objective)
        ck.logs.append(log)
        if on_iteration is not None:
            on_iteration(log)
        if extra_state is not None:
            ck.extra = extra_state()
        if folder is not None:
            save_checkpoint(ck, folder)
    return ck


def history_summary(logs: Sequence[IterationLog], names: Sequence[str]) -> list:
    """Per iteration: global best, mean personal best, mean / min C_i, parameter mean / std."""
    out = []
    for lg in logs:
        pb = lg.pbest_costs[np.isfinite(lg.pbest_costs)]
        out.append({'iteration': lg.iteration, 'gbest_cost': lg.gbest_cost,
                    'mean_pbest_cost': float(pb.mean()) if pb.size else math.nan,
                    'mean_cost': float(np.mean(lg.costs)), 'min_cost': float(np.min(lg.costs)),
                    'gbest': {n: float(v) for n, v in zip(names, lg.gbest_position)},
                    'param_mean': {n: float(v) for n, v in zip(names,
                                                               lg.positions.mean(axis=0))},
                    'param_std': {n: float(v) for n, v in zip(names, lg.positions.std(axis=0))},
                    'inertia_or_sigma': lg.inertia})
    return out


def params_dict(p) -> dict:
    """A PSOParams / CMAParams as a plain dict."""
    return asdict(p)


# the simulation objective and a whole optimisation run ----------------------------------------


class SimObjective:
    """PSO / CMA-ES objective on the batch engine: c_j of simulated trials of ``setting``.

    One call evaluates every given position on every given slot with one ``evaluate`` call
    (one config per trial: the executor splits them into batches of mixed configs).
    The tidy trial rows of the calls since the last ``take_rows()`` are kept.
    """

    def __init__(self, setting: ex.Setting, space: SearchSpace, index: Callable, seed: int,
                 executor=None, progress: Callable | None = None):
        self.setting, self.space, self.index, self.seed = setting, space, index, int(seed)
        self.executor, self.progress = executor, progress
        self.base = setting.robot_config()
        self.world = setting.world_config()
        self.radio = setting.radio_params()
        self._rows: list = []
        self.n_trials = 0

    def config_of(self, x) -> object:
        """The RobotConfig of position ``x`` (integer dimensions rounded)."""
        return config_from_dict(self.space.params(x), self.base)

    def __call__(self, X, k, particles, slots) -> np.ndarray:
        X = np.atleast_2d(np.asarray(X, dtype=float))
        slots = np.asarray(slots, dtype=np.int64)
        cfgs, trials, meta = [], [], []
        for x, i in zip(X, np.asarray(particles).tolist()):
            cfg = self.config_of(x)
            tid = np.asarray(self.index(k, i, slots)).tolist()
            cfgs += [cfg] * len(tid)
            trials += tid
            meta += [(int(i), int(s), self.space.params(x)) for s in slots.tolist()]
        recs = evaluate(cfgs, self.seed, trials, self.world, self.radio, self.setting.t_end,
                        executor=self.executor, progress=self.progress)
        self.n_trials += len(recs)
        for rec, (i, s, prm) in zip(recs, meta):
            extra = {'optimizer_iteration': int(k), 'particle': i, 'slot': s, **prm}
            self._rows.extend(ex.trial_rows([rec], self.setting, extra))
        return np.array([r['cost'] for r in recs], dtype=float).reshape(len(X), len(slots))

    def take_rows(self) -> list:
        """The trial rows gathered since the last call."""
        rows, self._rows = self._rows, []
        return rows


def make_optimiser(optimizer: str, variant: str, seed: int, params=None,
                   space: SearchSpace | None = None):
    """A fresh PSO (``optimizer='pso'``) or CMAES on the variant's budget and space."""
    space = SPACES[variant] if space is None else space
    if optimizer == 'pso':
        return PSO(space, params or PSO_VARIANTS[variant], seed)
    if optimizer == 'cmaes':
        if params is None or isinstance(params, PSOParams):
            params = CMAParams.same_budget(params or PSO_VARIANTS[variant])
        return CMAES(space, params, seed)
    raise ValueError(f"optimizer={optimizer!r} is not allowed: must be one of 'pso', 'cmaes'")


OPTIMIZERS = ('pso', 'cmaes')
VARIANTS = tuple(PSO_VARIANTS)


def optimise(setting: ex.Setting, optimizer: str = 'pso', variant: str = 'paper',
             params=None, seed: int = 1, out_dir: str | Path | None = None,
             resume: bool = False, executor=None, fmt: str = 'parquet',
             progress: Callable | None = None, on_iteration: Callable | None = None,
             doc_extra: dict | None = None) -> dict:
    """Optimise the walk and decision parameters of ``setting`` (u- in the paper).

    Writes into ``out_dir`` (if given): ``checkpoint.pkl`` after every iteration,
    ``evals/iter_NNNNN.<fmt>`` (the trial rows of each iteration), and at the end
    ``history.<fmt>`` (one row per iteration and particle), ``evaluations.<fmt>`` (every
    trial), ``best_params.yaml`` (the best position as a full flat robot config, usable as
    ``--params``) and ``summary.json``. Returns the summary document (``doc_extra`` merged
    in; ``wall_s`` is this call's wall time, the only field that differs between reruns).
    """
    wall0 = time.perf_counter()
    if optimizer not in OPTIMIZERS:
        raise ValueError(f'optimizer={optimizer!r} is not allowed: must be one of '
                         f'{", ".join(OPTIMIZERS)}')
    if variant not in PSO_VARIANTS:
        raise ValueError(f'variant={variant!r} is not allowed: must be one of '
                         f'{", ".join(PSO_VARIANTS)}')
    opt = make_optimiser(optimizer, variant, seed, params)
    space = opt.space
    objective = SimObjective(setting, space, opt.params.trial_index, seed, executor, progress)
    prm = params_dict(opt.params)
    prm.pop('iterations')           # a run may be resumed with more (or fewer) iterations
    signature = {'optimizer': optimizer, 'variant': variant, 'seed': int(seed),
                 'params': prm, 'space': asdict(space), 'setting': setting.to_dict(),
                 'format': fmt}
    folder = None if out_dir is None else Path(out_dir)
    if folder is not None:
        (folder / 'evals').mkdir(parents=True, exist_ok=True)

    def after(log: IterationLog) -> None:
        rows = objective.take_rows()
        if folder is not None:
            ex.write_table(rows, folder / 'evals' / f'iter_{log.iteration:05d}', fmt)
        if on_iteration is not None:
            on_iteration(log)

    def extra_state() -> dict:
        return {'n_trials': objective.n_trials}

    start = opt
    if resume:
        start = load_checkpoint(folder, signature)
        if opt.params.iterations < len(start.logs):
            raise ValueError(f'iterations={opt.params.iterations} is out of range: the '
                             f'checkpoint in {folder} already has {len(start.logs)}')
        start.optimiser.params = replace(start.optimiser.params,
                                         iterations=opt.params.iterations)
        objective.n_trials = start.extra.get('n_trials', 0)
    ck = run_optimiser(start, objective, folder, signature, False, after, extra_state)
    opt = ck.optimiser
    logs = ck.logs
    best_x, best_c = opt.best()
    best_params = space.params(best_x)
    found = next((lg.iteration for lg in logs if lg.gbest_cost == best_c), None)
    doc = {'kind': 'optimise', 'optimizer': optimizer, 'variant': variant, 'seed': int(seed),
           'setting': setting.to_dict(), 'optimizer_params': params_dict(opt.params),
           'space': {'names': list(space.names), 'lower': list(space.lower),
                     'upper': list(space.upper), 'integer': list(space.integer),
                     'start': list(space.start)},
           'best': {'params': best_params, 'cost': best_c, 'iteration': found},
           'paper_p_star': dict(PAPER_P_STAR),
           'iterations': len(logs), 'trials': int(objective.n_trials),
           'trials_per_iteration': int(opt.params.trials_per_iteration),
           'history': history_summary(logs, space.names), 'code_version': ex.code_version()}
    if isinstance(opt, CMAES):
        doc['best_mean'] = {'params': space.params(opt.mean_position())}
    doc.update(doc_extra or {})
    if folder is not None:
        hist = [row for lg in logs for row in lg.rows(space.names)]
        files = {'history': ex.write_table(hist, folder / 'history', fmt).name}
        parts = sorted((folder / 'evals').glob(f'iter_*.{fmt}'))
        if parts:
            import pandas as pd
            df = pd.concat([ex.read_table(p) for p in parts], ignore_index=True)
            files['evaluations'] = ex.write_table(df, folder / 'evaluations', fmt).name
        save_config(objective.config_of(best_x), folder / 'best_params.yaml')
        files['best_params'] = 'best_params.yaml'
        files['checkpoint'] = CHECKPOINT
        doc['files'] = files
    doc['wall_s'] = time.perf_counter() - wall0
    if folder is not None:
        ex.write_summary(doc, folder)
    return doc
