"""``reproduce``: the paper's pipeline end to end, and its report (from the result files).

Per preset (``paper``, ``rugbotsim``), in ``out/<preset>/``:

1. ``pso/``: PSO of gamma0, gamma, tau, theta_c, theta_o for u- at f = 0.48 (the preset's
   PSO variant and search space, ``core.pso``) -> our P*;
2. ``cmaes/``: CMA-ES on the same budget (``--no-cmaes`` skips it);
3. ``validation/``: every candidate parameter set (our PSO P*, CMA-ES best and mean, the
   preset's own parameters, P0) on the same ``validation_trials`` fresh trials (indices from
   ``VALIDATION_TRIAL0``, never used by an optimiser), u-: cost C (mean + w std of c_j) and the
   paired change of mean c between PSO and CMA-ES -- does PSO earn its place?;
4. ``eta/``, ``fill/``, ``compare/``: with the walk and decision parameters from our PSO
   (``params_from='pso'``, the pipeline as the paper ran it) or the preset's
   (``params_from='preset'``): the eta search (u^s at the five ``ETA_GRID`` values, u- and u+
   as references, f = 0.48), the fill sweep (u-, u+, u^s at the preset's eta, f in
   ``FILL_GRID``) and the three strategies at f = 0.48 (samples logged for the heat map).
   ``trials`` randomized trials per setting, trial indices 0..trials-1 of the same seed for
   every setting (shared pattern seeds). Settings that occur in several of the three (u-, u+
   and u^s at f = 0.48) run once and are shared.

Then ``out/figures/`` (``core.figures.make_figures`` over ``out``), ``out/timing.json``
(wall seconds and trials per stage) and ``out/report.md`` (``write_report``, from the files).

Budgets (``BUDGETS``): ``full`` is the paper's (PSO 30 x 16 x 50, the authors' 25 x (10 + 5 x
10) x 50 for rugbotsim, 100 trials per setting, 100 validation trials, T_end = 1200 s,
dt = 50 ms); ``small`` is a miniature for tests and CI (2 iterations of 4 particles x 2
evaluations, 4 trials, T_end = 300 s, dt = 100 ms) that runs in seconds and exercises every
stage; the numbers it gives mean nothing.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
import json
import math
import os
from pathlib import Path
import time
from typing import Callable, Sequence

import numpy as np

from swarm_analysis.core import experiments as ex
from swarm_analysis.core import pso as opt
from swarm_analysis.core import stats
from swarm_analysis.core.figures import make_figures
from swarm_analysis.core.machine import describe as describe_machine
from swarm_robot.core.metrics import particle_cost
from swarm_robot.core.params import config_to_dict, preset

VALIDATION_TRIAL0 = 10_000_000
PAPER_HEADLINE = {'positive': {'decision_time': -20.52, 'accuracy': -0.78},
                  'none': {'decision_time': -22.10, 'accuracy': -1.22}}
PRESET_ETA = {'paper': 1000.0, 'rugbotsim': 1500.0}


@dataclass(frozen=True)
class Budget:
    """How much of everything the pipeline runs."""

    pso_iterations: int | None = None     # None: the variant's own
    pso_particles: int | None = None
    pso_evals: int | None = None
    pso_extra_evals: int | None = None
    trials: int = 100
    validation_trials: int = 100
    t_end: float = 1200.0
    dt: float = 0.05

    def __post_init__(self):
        for name in ('pso_iterations', 'pso_particles', 'pso_evals', 'pso_extra_evals'):
            v = getattr(self, name)
            lo = 0 if name == 'pso_extra_evals' else 1
            if v is not None and (int(v) != v or v < lo):
                raise ValueError(f'{name}={v} is out of range: must be an integer >= {lo}')
        for name in ('trials', 'validation_trials'):
            v = getattr(self, name)
            if int(v) != v or v < 2:
                raise ValueError(f'{name}={v} is out of range: must be an integer >= 2 '
                                 '(bootstrap intervals)')
        if not (0.0 < self.t_end <= 1e7):
            raise ValueError(f't_end={self.t_end} is out of range: must be in (0, 1e7] s')

    def pso_params(self, variant: str) -> opt.PSOParams:
        """The variant's PSOParams with this budget's overrides."""
        base = opt.PSO_VARIANTS[variant]
        change = {k: v for k, v in (('iterations', self.pso_iterations),
                                    ('particles', self.pso_particles),
                                    ('evals', self.pso_evals)) if v is not None}
        if base.extra_evals and self.pso_extra_evals is not None:
            change['extra_evals'] = self.pso_extra_evals      # only where the variant has them
        p = replace(base, **change)
        if p.extra_evals and p.n_extra_particles == 0:
            p = replace(p, extra_share=1.0 / p.particles)
        return p


BUDGETS = {
    'full': Budget(),
    'small': Budget(pso_iterations=2, pso_particles=4, pso_evals=2, pso_extra_evals=2,
                    trials=4, validation_trials=4, t_end=300.0, dt=0.1),
}


def _timed(timing: dict, name: str, trials: int):
    class _T:
        def __enter__(self):
            self.t0 = time.perf_counter()

        def __exit__(self, *exc):
            timing[name] = {'wall_s': time.perf_counter() - self.t0, 'trials': int(trials)}
    return _T()


def _base_setting(preset_name: str, budget: Budget, **kw) -> ex.Setting:
    return ex.Setting(preset=preset_name, t_end=budget.t_end, dt=budget.dt, **kw)


def validation_stage(preset_name: str, candidates: dict, budget: Budget, seed: int,
                     std_weight: float, out: Path, executor, fmt: str,
                     progress: Callable | None = None) -> dict:
    """Every candidate parameter set (name -> params dict) on the same fresh u- trials."""
    settings = [_base_setting(preset_name, budget, strategy='none', label=name,
                              overrides=tuple(sorted(prm.items())))
                for name, prm in candidates.items()]
    trials = range(VALIDATION_TRIAL0, VALIDATION_TRIAL0 + budget.validation_trials)
    res = ex.run_experiment(settings, seed, trials, executor, progress)
    doc = {'kind': 'validation', 'preset': preset_name, 'seed': seed,
           'trials': budget.validation_trials, 'first_trial': VALIDATION_TRIAL0,
           'std_weight': std_weight, 'candidates': {}}
    costs = {}
    for i, (s, rows) in enumerate(zip(settings, res.trials)):
        c = np.array([r['cost'] for r in rows], dtype=float)
        costs[s.label] = rows
        d = ex.summarize(rows, stats.stat_rng(seed, 5, i))
        d['params'] = candidates[s.label]
        d['C'] = particle_cost(c, std_weight)
        d['cost_mean_ci95'] = list(stats.bootstrap_ci(c, stats.stat_rng(seed, 6, i)))
        doc['candidates'][s.label] = d
    if 'pso' in costs and 'cmaes' in costs:
        doc['pso_vs_cmaes'] = stats.pct_change_ci(
            [r['cost'] for r in costs['cmaes']], [r['cost'] for r in costs['pso']],
            stats.stat_rng(seed, 7))
    ex.write_results(out, {'trials': [r for rows in res.trials for r in rows]}, doc, fmt)
    return doc


def _setting_key(s: ex.Setting) -> tuple:
    cfg = s.robot_config()
    return (s.strategy, cfg.strategy.eta if s.strategy == 'soft' else None, s.fill)


def experiment_settings(preset_name: str, budget: Budget, overrides: dict) -> tuple:
    """(compare, eta sweep, fill sweep, unique runs) settings of the experiment stage."""
    eta_p = PRESET_ETA[preset_name]
    base = _base_setting(preset_name, budget, overrides=tuple(sorted(overrides.items())))
    eta_set = ex.sweep_settings('eta', ex.ETA_GRID, base)
    fill_set = ex.sweep_settings('fill', ex.FILL_GRID, replace(base, eta=eta_p))
    cmp_set = [replace(base, strategy=s, label=s, eta=eta_p if s == 'soft' else None)
               for s in ('none', 'positive', 'soft')]
    unique: dict = {}
    for s in cmp_set + eta_set + fill_set:
        unique.setdefault(_setting_key(s), replace(s, label=f'{s.strategy}-{len(unique)}',
                                                   sweep='', value=math.nan))
    return cmp_set, eta_set, fill_set, list(unique.values())


def experiment_stage(preset_name: str, budget: Budget, seed: int, overrides: dict,
                     out: Path, executor, fmt: str,
                     progress: Callable | None = None) -> dict:
    """The eta search, the fill sweep and the f = 0.48 comparison, run as one submission."""
    cmp_set, eta_set, fill_set, runs = experiment_settings(preset_name, budget, overrides)
    key = _setting_key
    log = [key(s) in {key(c) for c in cmp_set} for s in runs]
    recs = ex.run_settings(runs, seed, range(budget.trials), executor, progress,
                           log_samples=log)
    rec_of = {key(s): r for s, r in zip(runs, recs)}
    docs = {}
    for name, sets in (('compare', cmp_set), ('eta', eta_set), ('fill', fill_set)):
        res = ex.ExperimentResult(list(sets))
        for s in sets:
            r = rec_of[key(s)]
            res.trials.append(ex.trial_rows(r, s))
            res.robots.append(ex.robot_rows(r, s))
            res.samples.append(ex.sample_rows(r, s) if name == 'compare' else [])
        if name == 'compare':
            doc = {'kind': 'compare'}
            doc.update(ex.compare_doc(sets, res, seed))
        else:
            param = 'eta' if name == 'eta' else 'fill'
            doc = {'kind': 'sweep', 'param': param,
                   'values': list(ex.ETA_GRID if name == 'eta' else ex.FILL_GRID),
                   'results': ex.sweep_doc(sets, res, seed)}
        doc.update({'preset': preset_name, 'seed': seed, 'trials': budget.trials,
                    'parameters': config_to_dict(sets[-1].robot_config()),
                    'code_version': ex.code_version()})
        tables = {'trials': [r for rows in res.trials for r in rows],
                  'robots': [r for rows in res.robots for r in rows],
                  'samples': [r for rows in res.samples for r in rows]}
        ex.write_results(out / name, tables, doc, fmt)
        docs[name] = doc
    docs['unique_settings'] = len(runs)
    return docs


def _resumable(resume: bool, folder: Path) -> bool:
    return bool(resume) and (folder / opt.CHECKPOINT).exists()


def run_pipeline(out_dir: str | Path, presets: Sequence[str] = ('paper', 'rugbotsim'),
                 budget: Budget = BUDGETS['full'], seed: int = 1, executor=None,
                 params_from: str = 'pso', cmaes: bool = True, resume: bool = False,
                 fmt: str = 'parquet', progress_factory: Callable | None = None,
                 command: str = '') -> dict:
    """Run every stage (module doc); returns the timing document (also in timing.json).

    ``progress_factory(desc, total[, unit])`` may return a context manager yielding
    ``update(n)`` (unit 'trial' unless given: 'folder' for the figures).
    """
    if params_from not in ('pso', 'preset'):
        raise ValueError(f"params_from={params_from!r} is not allowed: must be 'pso' or "
                         "'preset'")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    timing: dict = {}
    wall0 = time.perf_counter()

    def bar(desc, total, unit='trial'):
        if progress_factory is None:
            import contextlib
            return contextlib.nullcontext(None)
        return progress_factory(desc, total, unit) if unit != 'trial' else \
            progress_factory(desc, total)

    for p in presets:
        variant = p
        pp = budget.pso_params(variant)
        u_minus = _base_setting(p, budget, strategy='none', label='pso')
        n_opt = pp.iterations * pp.trials_per_iteration
        with _timed(timing, f'{p}/pso', n_opt), bar(f'{p} pso', n_opt) as upd:
            pso_doc = opt.optimise(u_minus, 'pso', variant, pp, seed, out / p / 'pso',
                                   _resumable(resume, out / p / 'pso'), executor, fmt, upd)
        candidates = {'pso': pso_doc['best']['params']}
        if cmaes:
            cp = opt.CMAParams.same_budget(pp)
            n_c = cp.iterations * cp.trials_per_iteration
            with _timed(timing, f'{p}/cmaes', n_c), bar(f'{p} cmaes', n_c) as upd:
                cma_doc = opt.optimise(replace(u_minus, label='cmaes'), 'cmaes', variant, cp,
                                       seed, out / p / 'cmaes',
                                       _resumable(resume, out / p / 'cmaes'), executor, fmt,
                                       upd)
            candidates['cmaes'] = cma_doc['best']['params']
            candidates['cmaes_mean'] = cma_doc['best_mean']['params']
        own = config_to_dict(preset(p))
        candidates['preset'] = {k: own[k] for k in ex.PSO_PARAMS}
        space = opt.SPACES[variant]
        candidates['P0'] = space.params(space.start)
        n_v = budget.validation_trials * len(candidates)
        with _timed(timing, f'{p}/validation', n_v), bar(f'{p} validation', n_v) as upd:
            validation_stage(p, candidates, budget, seed, pp.std_weight, out / p / 'validation',
                             executor, fmt, upd)
        overrides = candidates['pso'] if params_from == 'pso' else {}
        n_e = budget.trials * len(experiment_settings(p, budget, overrides)[3])
        with _timed(timing, f'{p}/experiments', n_e), bar(f'{p} experiments', n_e) as upd:
            experiment_stage(p, budget, seed, overrides, out / p, executor, fmt, upd)
    n_folders = sum(1 for _ in out.rglob('summary.json'))
    workers = max(1, min(int(getattr(executor, 'workers', 1)), os.cpu_count() or 1))
    with _timed(timing, 'figures', 0), bar('figures', n_folders, 'folder') as upd:
        figs = make_figures(out, out / 'figures', upd, workers)
    doc = {'kind': 'timing', 'command': command, 'presets': list(presets),
           'budget': asdict(budget), 'seed': seed, 'params_from': params_from,
           'cmaes': cmaes, 'executor': getattr(executor, 'name', 'inline'),
           'workers': getattr(executor, 'workers', 1), 'machine': describe_machine(),
           'stages': timing, 'figures': len(figs), 'code_version': ex.code_version()}
    doc['wall_s'] = time.perf_counter() - wall0
    (out / 'timing.json').write_text(ex.json_text(doc) + '\n')
    write_report(out)
    return doc




# the report ----------------------------------------------------------------------------------


def _load(path: Path) -> dict | None:
    return json.loads(path.read_text()) if path.exists() else None


def _f(x, spec: str = '.1f') -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return 'n/a'
    return format(x, spec)


def _pct(ch: dict | None) -> str:
    if not ch:
        return 'n/a'
    lo, hi = ch.get('pct_ci', [None, None])
    return f'{_f(ch.get("pct"), "+.2f")} % [{_f(lo, "+.2f")}, {_f(hi, "+.2f")}]'


def _param_table(pso_doc, cma_doc, space_doc, own: dict, preset_name: str) -> list:
    names = space_doc['names']
    head = ['parameter', 'bounds', 'P0', f'preset `{preset_name}`', 'paper P*', 'our PSO P*']
    if cma_doc:
        head += ['CMA-ES best', 'CMA-ES mean']
    lines = ['| ' + ' | '.join(head) + ' |', '|' + '---|' * len(head)]
    for i, n in enumerate(names):
        row = [n, f'[{space_doc["lower"][i]:g}, {space_doc["upper"][i]:g}]',
               f'{space_doc["start"][i]:g}', f'{own[n]:g}', f'{opt.PAPER_P_STAR[n]:g}',
               f'{pso_doc["best"]["params"][n]:.0f}']
        if cma_doc:
            row += [f'{cma_doc["best"]["params"][n]:.0f}',
                    f'{cma_doc["best_mean"]["params"][n]:.0f}']
        lines.append('| ' + ' | '.join(row) + ' |')
    return lines


def _preset_section(root: Path, p: str) -> list:
    d = root / p
    pso_doc = _load(d / 'pso' / 'summary.json')
    cma_doc = _load(d / 'cmaes' / 'summary.json')
    val = _load(d / 'validation' / 'summary.json')
    eta = _load(d / 'eta' / 'summary.json')
    fill = _load(d / 'fill' / 'summary.json')
    cmp_ = _load(d / 'compare' / 'summary.json')
    L = [f'## Preset `{p}`', '']
    if pso_doc:
        op = pso_doc['optimizer_params']
        L += ['### Parameter optimisation (u-, f = 0.48)', '',
              f'PSO variant `{pso_doc["variant"]}`: {op["particles"]} particles x '
              f'{op["evals"]} evaluations'
              + (f' (+{op["extra_evals"]} for the best {op["extra_share"]:.0%})'
                 if op['extra_evals'] else '')
              + f' x {op["iterations"]} iterations = {pso_doc["trials"]} trials; inertia '
              f'{op["w_start"]:g} -> {op["w_end"]:g}, c_p = {op["c_p"]:g}, c_g = {op["c_g"]:g}, '
              f'cost mean + {op["std_weight"]:g} std. Best cost C* = '
              f'{_f(pso_doc["best"]["cost"], ".3f")} (iteration {pso_doc["best"]["iteration"]}).'
              + (f' CMA-ES on the same budget ({cma_doc["optimizer_params"]["popsize"]} x '
                 f'{cma_doc["optimizer_params"]["evals"]} x '
                 f'{cma_doc["optimizer_params"]["iterations"]} = {cma_doc["trials"]} trials): '
                 f'best C = {_f(cma_doc["best"]["cost"], ".3f")}.' if cma_doc else ''), '']
        own = config_to_dict(preset(p))
        L += _param_table(pso_doc, cma_doc, pso_doc['space'], own, p) + ['']
    if val:
        L += [f'Validation: every candidate on the same {val["trials"]} fresh trials '
              f'(u-, f = 0.48; C = mean + {val["std_weight"]:g} std of c_j, lower is better):',
              '', '| candidate | C | mean c_j [95 % CI] | mean decision time s | accuracy | '
              'undecided |', '|---|---|---|---|---|---|']
        for name, c in val['candidates'].items():
            lo, hi = c['cost_mean_ci95']
            L.append(f'| {name} | {_f(c["C"], ".3f")} | {_f(c["cost"], ".3f")} '
                     f'[{_f(lo, ".3f")}, {_f(hi, ".3f")}] | '
                     f'{_f(c["decision_time"]["mean"])} | {_f(c["accuracy"]["mean"], ".4f")} | '
                     f'{_f(c["undecided_fraction"], ".2f")} |')
        opt_c = {'pso': pso_doc['best']['cost'] if pso_doc else None,
                 'cmaes': cma_doc['best']['cost'] if cma_doc else None}
        seen = [f'{n}: C = {_f(c, ".3f")} in the run vs {_f(val["candidates"][n]["C"], ".3f")} '
                'on the fresh trials' for n, c in opt_c.items()
                if c is not None and n in val['candidates']]
        if seen:
            L += ['', 'The best of a noisy search is optimistic (the lowest of many noisy '
                  'estimates): ' + '; '.join(seen) + '.']
        if 'pso_vs_cmaes' in val:
            ch = val['pso_vs_cmaes']
            lo, hi = ch['pct_ci']
            if lo is not None and hi is not None and hi < 0:
                verdict = "PSO's P* is better than CMA-ES's best (the interval excludes 0)"
            elif lo is not None and hi is not None and lo > 0:
                verdict = "CMA-ES's best is better than PSO's P* (the interval excludes 0)"
            else:
                verdict = 'no significant difference between PSO and CMA-ES on this budget'
            L += ['', f"PSO vs CMA-ES (paired, mean c_j of PSO's P* relative to CMA-ES's "
                  f'best): {_pct(ch)}: {verdict}.']
        L.append('')
    if eta:
        L += ['### eta search (u^s, f = 0.48)', '',
              '| setting | mean decision time s [95 % CI] | vs u+ | vs u- | accuracy | '
              'vs u+ | undecided |', '|---|---|---|---|---|---|---|']
        for lab, r in eta['results'].items():
            ci = r['decision_time'].get('mean_ci95', [None, None])
            cv = r.get('change_vs', {})
            L.append(f'| {lab} | {_f(r["decision_time"]["mean"])} [{_f(ci[0])}, {_f(ci[1])}] '
                     f'| {_pct(cv.get("positive", {}).get("decision_time"))} '
                     f'| {_pct(cv.get("none", {}).get("decision_time"))} '
                     f'| {_f(r["accuracy"]["mean"], ".4f")} '
                     f'| {_pct(cv.get("positive", {}).get("accuracy"))} '
                     f'| {_f(r["undecided_fraction"], ".2f")} |')
        L.append('')
    if fill:
        L += [f'### Fill-ratio sweep (u^s at eta = {PRESET_ETA[p]:g})', '',
              '| f | strategy | mean decision time s | median | accuracy | undecided | '
              'correct |', '|---|---|---|---|---|---|---|']
        for lab, r in fill['results'].items():
            L.append(f'| {r["value"]:g} | {r["strategy"]} | {_f(r["decision_time"]["mean"])} '
                     f'| {_f(r["decision_time"]["median"])} '
                     f'| {_f(r["accuracy"]["mean"], ".4f")} '
                     f'| {_f(r["undecided_fraction"], ".2f")} '
                     f'| {_f(r["correct_fraction"], ".2f")} |')
        L.append('')
    if cmp_ and 'soft' in cmp_:
        L += [f'### Headline: u^s (eta = {PRESET_ETA[p]:g}) at f = 0.48, {cmp_["trials"]} '
              'trials per strategy', '',
              '| u^s vs | decision time, ours [95 % CI] | paper | accuracy, ours [95 % CI] | '
              'paper |', '|---|---|---|---|---|']
        for ref, name in (('positive', 'u+'), ('none', 'u-')):
            ch = cmp_['soft'].get('change_vs', {}).get(ref, {})
            L.append(f'| {name} | {_pct(ch.get("decision_time"))} | '
                     f'{PAPER_HEADLINE[ref]["decision_time"]:+.2f} % | '
                     f'{_pct(ch.get("accuracy"))} | {PAPER_HEADLINE[ref]["accuracy"]:+.2f} % |')
        L += ['', "Accuracy changes are relative changes of the mean accuracy (the paper's "
              '"0.78 % loss"); the absolute differences are in compare/summary.json '
              '(`diff`, `diff_ci`).', '']
    return L


def write_report(out_dir: str | Path) -> Path:
    """``report.md`` of a pipeline folder, from its files (timing.json, summaries, figures)."""
    root = Path(out_dir)
    timing = _load(root / 'timing.json') or {}
    presets = timing.get('presets') or sorted(p.name for p in root.iterdir()
                                              if (p / 'pso' / 'summary.json').exists())
    b = timing.get('budget', {})
    L = ["# Reproduction of the paper's pipeline", '',
         'Generated by `swarm-analysis reproduce` (swarm_analysis.core.report) from the result '
         'files in this folder.', '']
    if timing.get('command'):
        L += ['Command:', '', f'    {timing["command"]}', '']
    L += [f'Code: {timing.get("code_version", "?")}; seed {timing.get("seed", "?")}; '
          f'machine: {timing.get("machine", "?")}; executor {timing.get("executor", "?")} '
          f'with {timing.get("workers", "?")} worker(s).', '',
          f'Budget: {b.get("trials", "?")} trials per setting, {b.get("validation_trials", "?")} '
          f'validation trials, T_end = {b.get("t_end", "?")} s, dt = {b.get("dt", "?")} s; '
          f'walk and decision parameters of the experiments from: '
          f'{timing.get("params_from", "?")}.', '']
    if timing.get('stages'):
        L += ['## Where the time goes', '', '| stage | trials | wall s | share |',
              '|---|---|---|---|']
        total = timing.get('wall_s') or sum(v['wall_s'] for v in timing['stages'].values())
        for name, v in timing['stages'].items():
            L.append(f'| {name} | {v["trials"]} | {v["wall_s"]:.1f} | '
                     f'{100 * v["wall_s"] / total if total else 0:.0f} % |')
        L += [f'| total | | {total:.1f} | |', '']
    for p in presets:
        L += _preset_section(root, p)
    figs = sorted((root / 'figures').glob('*.png'))
    if figs:
        L += ['## Figures', '']
        L += [f'- [{f.stem}](figures/{f.name}) ([PDF](figures/{f.stem}.pdf))' for f in figs]
        L.append('')
    path = root / 'report.md'
    path.write_text('\n'.join(L))
    return path
