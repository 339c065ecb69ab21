"""Results of live trials (scripts/run_trial.sh, run_experiment.sh) as tidy records.

A live trial leaves ``result.json`` (trial_monitor) and ``params.yaml`` (the parameter file
every node read) in its folder; ``load_live_results`` turns a folder of such trials into one
record per trial with the batch engine's field names (seed, strategy, decision_time, accuracy,
n_decided, n_correct, all_decided, n_robots), so the same summaries and tests serve both.
``batch_twin`` rebuilds the batch-engine run of the same trial: trial 0 of the same seed, with
the same robot parameters, fill, swarm size and T_end (the live trial's robots draw from the
streams of that batch trial's robots, swarm_robot.core.rng's seed layout).
"""

from __future__ import annotations

import json
from pathlib import Path

import yaml

from swarm_robot.core.params import config_from_dict, PARAM_GROUP, preset, RobotConfig

RECORD_KEYS = ('seed', 'strategy', 'decision_time', 'accuracy', 'n_decided', 'n_correct',
               'all_decided', 'n_robots', 'end_reason', 'fill', 't_end', 'rtf')


def trial_parameters(trial_dir: str | Path) -> dict:
    """The ``ros__parameters`` of a live trial's params.yaml."""
    return parameters_file(Path(trial_dir) / 'params.yaml')


def parameters_file(path: str | Path) -> dict:
    """The ``ros__parameters`` of a trial's parameter file (``/**: ros__parameters:``)."""
    data = yaml.safe_load(Path(path).read_text(encoding='utf-8')) or {}
    try:
        return dict(data['/**']['ros__parameters'])
    except (KeyError, TypeError):
        raise ValueError(f'{path}: expected "/**: ros__parameters:" at the top') from None


def robot_config(params: dict) -> RobotConfig:
    """The RobotConfig the live robots ran with (preset, then every overridden name)."""
    base = preset(params.get('preset', 'paper'))
    return config_from_dict({k: v for k, v in params.items() if k in PARAM_GROUP}, base)


def trial_cost(res: dict) -> float:
    """The paper's trial cost c_j (sum of the robots' eps_i) of a live result.json."""
    import math

    import numpy as np

    from swarm_robot.core.metrics import robot_costs
    robots = res.get('robots', [])
    if not robots or res.get('fill') is None:
        return math.nan
    nan = float('nan')
    eps = robot_costs(
        np.array([r['decision'] for r in robots]),
        np.array([nan if r['decision_time'] is None else r['decision_time'] for r in robots]),
        np.array([nan if r['alpha'] is None else r['alpha'] for r in robots]),
        np.array([nan if r['beta'] is None else r['beta'] for r in robots]),
        float(res['fill']), float(res['t_end']))
    return float(np.sum(eps))


def load_live_results(root: str | Path) -> list[dict]:
    """One record per trial folder below ``root`` holding a result.json, sorted by (strategy,
    seed). Lost robots count as undecided (the monitor already scored them so)."""
    root = Path(root)
    out = []
    for res_path in sorted(root.rglob('result.json')):
        res = json.loads(res_path.read_text())
        rec = {k: res.get(k) for k in RECORD_KEYS}
        rec['n_robots'] = rec['n_robots'] or len(res.get('robots', []))
        rec['cost'] = trial_cost(res)
        rec['lost_robots'] = res.get('lost_robots', [])
        rec['robot_decision_time'] = [r.get('decision_time') for r in res.get('robots', [])]
        rec['path'] = str(res_path.parent)
        out.append(rec)
    if not out:
        raise FileNotFoundError(f'no result.json below {root}')
    out.sort(key=lambda r: (r['strategy'], r['seed']))
    return out


def batch_twin(trial_dir: str | Path, t_end: float | None = None) -> dict:
    """Run the batch engine on the live trial's setting (trial 0 of its seed); its record."""
    from swarm_sim.core.batch import run_batch
    from swarm_sim.core.radio import RadioParams
    from swarm_sim.core.world import WorldConfig

    params = trial_parameters(trial_dir)
    cfg = robot_config(params)
    world = WorldConfig(n_robots=int(params['n_robots']), fill=float(params['fill']),
                        sensor=str(params.get('sensor', 'ideal')),
                        dt=float(params.get('control_period_s', 0.05)))
    radio = RadioParams(drop_prob=float(params.get('drop_prob', 0.0)))
    t = float(params['t_end']) if t_end is None else float(t_end)
    res = run_batch(cfg, int(params['seed']), [0], world=world, radio=radio, t_end=t)
    return res.records[0]
