"""Where batches of simulated trials run: in this process, a local process pool, or Ray.

The research layer (experiments, PSO, reproduce) asks for trials through one function,
``evaluate`` / ``evaluate_many``: each request is "these trials of this seed, each with its
robot config" (``EvalRequest``). The requests are planned into batch tasks (``BatchTask``, one
``swarm_sim.core.batch.run_batch`` call each), the tasks run on an executor, and the records
come back in the order of the request's trials.

``_plan`` is the one place that knows what ``run_batch`` accepts: a sequence of configs (one
per trial), so the whole request (all particles x re-evaluations of a PSO iteration) becomes one
batch, split only over the workers. With ``list_ok=False`` a request's trials are grouped by
config instead (first appearance order), each group one or more tasks (one config per batch).

Results never depend on how the trials are split: the engine gives trial j of seed s the same
record in any batch (docs/batch-engine.md, "Randomness"), and the records are put back in
request order, so the local pool with any number of workers, Ray and the in-process executor
all return identical records (tests: test_executors.py, test_executors_ray.py).

Executors (an explicit registry, ``EXECUTORS``):

- ``InlineExecutor``: runs every task in this process (tests, one-CPU machines).
- ``LocalExecutor(workers=None)``: a process pool of ``os.cpu_count()`` workers (fork start
  method where available), created on first use and kept until ``close()``; one task or one
  worker runs inline. Tasks are submitted largest first.
- ``RayExecutor(address='auto')``: tasks become Ray tasks (``ray.remote``); connects with
  ``ray.init(address=...)`` unless Ray is already initialised (then it uses that session and
  leaves it running). The worker processes must be able to import swarm_robot, swarm_sim and
  swarm_analysis: start every node of the cluster from a shell where
  ``source scripts/env.sh`` was run (or the same venv/PYTHONPATH).
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
import multiprocessing
import os
from typing import Callable, Sequence

import numpy as np

from swarm_robot.core.params import RobotConfig
from swarm_sim.core.radio import RadioParams
from swarm_sim.core.world import WorldConfig


@dataclass(frozen=True)
class EvalRequest:
    """Trials ``trials`` of ``seed``, trial k run with ``configs[k]`` (or one config for all).

    ``patterns`` optionally gives each trial its tile pattern (``run_batch(patterns=...)``).
    """

    configs: RobotConfig | tuple
    seed: int
    trials: tuple
    world: WorldConfig = field(default_factory=WorldConfig)
    radio: RadioParams = field(default_factory=RadioParams)
    t_end: float = 1200.0
    patterns: tuple | None = None
    log_samples: bool = False

    def __post_init__(self):
        trials = tuple(int(t) for t in self.trials)
        object.__setattr__(self, 'trials', trials)
        if isinstance(self.configs, RobotConfig):
            object.__setattr__(self, 'configs', (self.configs,) * len(trials))
        else:
            cfgs = tuple(self.configs)
            if len(cfgs) != len(trials):
                raise ValueError(f'configs has {len(cfgs)} entries for {len(trials)} trials: '
                                 'give one RobotConfig, or one per trial')
            for c in cfgs:
                if not isinstance(c, RobotConfig):
                    raise ValueError(f'configs entry {c!r} is not allowed: must be a '
                                     'RobotConfig')
            object.__setattr__(self, 'configs', cfgs)
        if self.patterns is not None:
            pats = tuple(np.asarray(p, dtype=bool) for p in self.patterns)
            if len(pats) != len(trials):
                raise ValueError(f'patterns has {len(pats)} entries for {len(trials)} trials')
            object.__setattr__(self, 'patterns', pats)
        if any(t < 0 for t in trials):
            raise ValueError(f'trials={min(trials)} is out of range: trial indices must be >= 0')


@dataclass(frozen=True)
class BatchTask:
    """One ``run_batch`` call: ``configs`` is a RobotConfig or a tuple (one per trial).

    ``slots`` says where each of its records goes: (request index, position in the request).
    """

    configs: RobotConfig | tuple
    seed: int
    trials: tuple
    world: WorldConfig
    radio: RadioParams
    t_end: float
    patterns: tuple | None
    log_samples: bool
    slots: tuple = ()

    @property
    def size(self) -> int:
        """Number of trials."""
        return len(self.trials)


def run_task(task: BatchTask) -> list:
    """Run one batch task (in whatever process) and return its records, in task order."""
    from swarm_sim.core.batch import run_batch

    cfg = task.configs if isinstance(task.configs, RobotConfig) else list(task.configs)
    res = run_batch(cfg, task.seed, list(task.trials), task.world, task.radio,
                    t_end=task.t_end,
                    patterns=None if task.patterns is None else list(task.patterns),
                    log_samples=task.log_samples)
    return res.records


MIN_CHUNK = 16
CHUNKS_PER_WORKER = 8


def _split(n: int, parts: int) -> list:
    """``parts`` contiguous ranges covering 0..n-1, sizes differing by at most one."""
    parts = max(1, min(parts, n))
    edges = np.linspace(0, n, parts + 1).round().astype(int)
    return [range(edges[i], edges[i + 1]) for i in range(parts) if edges[i + 1] > edges[i]]


def _plan(requests: Sequence[EvalRequest], workers: int, list_ok: bool) -> list:
    """Batch tasks for ``requests`` on ``workers`` workers (the only engine-aware function).

    Without ``list_ok`` (one config per batch) each request's trials are grouped by config.
    With it, all trials of the requests that share seed, world, radio, t_end, sample logging
    and pattern mode form one group, whatever their configs. Groups are then cut into
    contiguous chunks of at most ceil(total / workers) trials (and, with many trials, of about
    total / (8 workers) but at least 16), so that the workers get similar shares and progress
    advances in small steps.
    """
    groups: dict = {}    # key -> list of (request, position)
    for ri, req in enumerate(requests):
        for k, c in enumerate(req.configs):
            common = (req.seed, req.world, req.radio, float(req.t_end), req.log_samples,
                      req.patterns is None)
            key = common if list_ok else (ri, c)
            groups.setdefault(key, []).append((ri, k))
    total = sum(len(g) for g in groups.values())
    if total == 0:
        return []
    # at most an equal share per worker, and, for progress that moves smoothly, about
    # CHUNKS_PER_WORKER chunks per worker, but chunks of no fewer than ~MIN_CHUNK trials (the
    # engine's speed per trial is flat above ~16 trials a batch: docs/batch-engine.md)
    share = math.ceil(total / max(1, workers))
    target = max(1, min(share, max(MIN_CHUNK, math.ceil(total / (max(1, workers)
                                                                  * CHUNKS_PER_WORKER)))))
    tasks = []
    for slots in groups.values():
        for part in _split(len(slots), math.ceil(len(slots) / target)):
            sl = tuple(slots[i] for i in part)
            req0 = requests[sl[0][0]]
            cfgs = tuple(requests[ri].configs[k] for ri, k in sl)
            if len(set(cfgs)) == 1:
                cfgs = cfgs[0]
            pats = None
            if req0.patterns is not None:
                pats = tuple(requests[ri].patterns[k] for ri, k in sl)
            tasks.append(BatchTask(
                configs=cfgs, seed=int(req0.seed),
                trials=tuple(requests[ri].trials[k] for ri, k in sl), world=req0.world,
                radio=req0.radio, t_end=float(req0.t_end), patterns=pats,
                log_samples=req0.log_samples, slots=sl))
    return tasks


class InlineExecutor:
    """Runs every task in this process, in order."""

    name = 'inline'
    workers = 1

    def map(self, fn: Callable, tasks: Sequence, on_done: Callable | None = None) -> list:
        """``[fn(t) for t in tasks]``, calling ``on_done(task)`` after each."""
        out = []
        for t in tasks:
            out.append(fn(t))
            if on_done is not None:
                on_done(t)
        return out

    def close(self) -> None:
        """Nothing to release."""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class LocalExecutor(InlineExecutor):
    """A process pool of ``workers`` processes (default ``os.cpu_count()``)."""

    name = 'local'

    def __init__(self, workers: int | None = None):
        n = (os.cpu_count() or 1) if workers is None else int(workers)
        if n < 1:
            raise ValueError(f'workers={workers} is out of range: must be >= 1')
        self.workers = n
        self._pool = None

    def _get_pool(self):
        if self._pool is None:
            from concurrent.futures import ProcessPoolExecutor
            methods = multiprocessing.get_all_start_methods()
            ctx = multiprocessing.get_context('fork' if 'fork' in methods else None)
            self._pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=ctx)
        return self._pool

    def map(self, fn: Callable, tasks: Sequence, on_done: Callable | None = None) -> list:
        """Run ``fn`` over ``tasks`` on the pool (largest first); results in task order."""
        if self.workers == 1 or len(tasks) <= 1:
            return super().map(fn, tasks, on_done)
        from concurrent.futures import as_completed
        pool = self._get_pool()
        order = sorted(range(len(tasks)), key=lambda i: -getattr(tasks[i], 'size', 1))
        futures = {pool.submit(fn, tasks[i]): i for i in order}
        out = [None] * len(tasks)
        for fut in as_completed(futures):
            i = futures[fut]
            out[i] = fut.result()
            if on_done is not None:
                on_done(tasks[i])
        return out

    def close(self) -> None:
        """Shut the pool down (waits for its workers)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


class RayExecutor(InlineExecutor):
    """Tasks as Ray tasks on a cluster (``address`` 'auto', 'HOST:PORT' or 'local')."""

    name = 'ray'

    def __init__(self, address: str = 'auto'):
        import ray

        self._ray = ray
        self._owns = False
        if not ray.is_initialized():
            try:
                if address == 'local':
                    ray.init(include_dashboard=False, log_to_driver=False)
                else:
                    ray.init(address=address, log_to_driver=False)
            except (ConnectionError, RuntimeError) as exc:
                raise ValueError(f'--address {address}: cannot connect to a Ray cluster '
                                 f'({exc}); start one with `ray start --head`, or use '
                                 '--address local for a private one') from exc
            self._owns = True
        self.address = address
        self._remote = ray.remote(num_cpus=1)(run_task_remote)
        self.workers = max(1, int(ray.cluster_resources().get('CPU', 1)))

    def map(self, fn: Callable, tasks: Sequence, on_done: Callable | None = None) -> list:
        """Submit every task (largest first), collect as they finish; results in task order."""
        ray = self._ray
        remote = self._remote if fn is run_task else ray.remote(num_cpus=1)(fn)
        order = sorted(range(len(tasks)), key=lambda i: -getattr(tasks[i], 'size', 1))
        refs = {remote.remote(tasks[i]): i for i in order}
        out = [None] * len(tasks)
        pending = list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                i = refs[ref]
                out[i] = ray.get(ref)
                if on_done is not None:
                    on_done(tasks[i])
        return out

    def close(self) -> None:
        """Shut Ray down if this executor started it."""
        if self._owns and self._ray.is_initialized():
            self._ray.shutdown()
        self._owns = False


def run_task_remote(task: BatchTask) -> list:
    """``run_task`` under another name (what Ray wraps)."""
    return run_task(task)


EXECUTORS: dict[str, type] = {
    'inline': InlineExecutor,
    'local': LocalExecutor,
    'ray': RayExecutor,
}


def make_executor(name: str = 'local', address: str = 'auto', workers: int | None = None):
    """Executor ``name`` from ``EXECUTORS`` ('local' takes ``workers``, 'ray' ``address``)."""
    if name not in EXECUTORS:
        raise ValueError(f'executor={name!r} is not allowed: must be one of '
                         f'{", ".join(repr(k) for k in EXECUTORS)}')
    if name == 'local':
        return LocalExecutor(workers)
    if name == 'ray':
        return RayExecutor(address)
    return InlineExecutor()


def evaluate_many(requests: Sequence[EvalRequest], executor=None, progress=None,
                  list_ok: bool = True) -> list:
    """Records of every request (a list per request, in its trials' order).

    Args:
        requests: what to run.
        executor: an executor from ``make_executor`` (default: in this process).
        progress: optional callable ``progress(n_trials_done)`` after each finished task.
        list_ok: give ``run_batch`` one config per trial (default); False groups the trials
            by config, one config per batch (the same records: a test checks it).
    """
    requests = list(requests)
    executor = InlineExecutor() if executor is None else executor
    tasks = _plan(requests, executor.workers, list_ok)
    done_cb = None if progress is None else (lambda t: progress(t.size))
    results = executor.map(run_task, tasks, done_cb)
    out = [[None] * len(r.trials) for r in requests]
    for task, recs in zip(tasks, results):
        if len(recs) != task.size:
            raise RuntimeError(f'run_batch returned {len(recs)} records for {task.size} trials')
        for (ri, pos), rec in zip(task.slots, recs):
            out[ri][pos] = rec
    return out


_WORLD = WorldConfig()
_RADIO = RadioParams()


def evaluate(configs, seed: int, trials, world: WorldConfig = _WORLD,
             radio: RadioParams = _RADIO, t_end: float = 1200.0, patterns=None,
             log_samples: bool = False, executor=None, progress=None,
             list_ok: bool = True) -> list:
    """Records of trials ``trials`` of ``seed``, trial k with ``configs[k]`` (or one config).

    The single entry point of the research layer into the batch engine (see module doc).
    """
    req = EvalRequest(configs, seed, tuple(trials), world, radio, t_end,
                      None if patterns is None else tuple(patterns), log_samples)
    return evaluate_many([req], executor, progress, list_ok)[0]
