"""Tests of ``swarm-analysis pso``: bit-reproducible output, checkpoints and --resume."""

import json
import pickle

import pandas as pd

from swarm_analysis.cli import main
from swarm_analysis.core import pso
from swarm_robot.core.params import load_config

TINY = ['--particles', '3', '--evals', '2', '--t-end', '100', '--dt', '0.1', '--seed', '5',
        '--no-progress', '--workers', '2', '--json']


def _run(capsys, argv):
    assert main(argv) == 0
    doc = json.loads(capsys.readouterr().out)
    return doc, {k: v for k, v in doc.items() if k != 'wall_s'}


def test_same_seed_same_json_and_resume(capsys, tmp_path):
    a, a_cmp = _run(capsys, ['pso', '--iterations', '3', '--out', str(tmp_path / 'a'), *TINY])
    b, b_cmp = _run(capsys, ['pso', '--iterations', '3', '--out', str(tmp_path / 'b'), *TINY])
    assert 'wall_s' in a and a_cmp == b_cmp
    assert a['trials'] == 3 * 3 * 2 and len(a['history']) == 3
    assert set(a['best']['params']) == set(pso.PSO_PARAMS)
    assert isinstance(a['best']['params']['theta_o'], int)
    # interrupted after 2 iterations, then resumed to 3: the same output
    _run(capsys, ['pso', '--iterations', '2', '--out', str(tmp_path / 'c'), *TINY])
    with open(tmp_path / 'c' / 'checkpoint.pkl', 'rb') as fh:
        assert len(pickle.load(fh).logs) == 2
    c, c_cmp = _run(capsys, ['pso', '--iterations', '3', '--out', str(tmp_path / 'c'),
                             '--resume', *TINY])
    assert c_cmp == a_cmp
    assert main(['pso', '--iterations', '3', '--out', str(tmp_path / 'c'), '--resume',
                 '--fill', '0.52', *TINY]) == 2     # other settings than the checkpoint's
    assert 'other settings' in capsys.readouterr().err
    hist = pd.read_parquet(tmp_path / 'c' / 'history.parquet')
    assert len(hist) == 9 and sorted(set(hist['iteration'])) == [0, 1, 2]
    ev = pd.read_parquet(tmp_path / 'c' / 'evaluations.parquet')
    assert len(ev) == 18 and ev['trial'].is_unique
    cfg = load_config(tmp_path / 'a' / 'best_params.yaml')
    assert cfg.decision.theta_o == a['best']['params']['theta_o']
    assert cfg.strategy.strategy == 'none'


def test_cmaes_and_rugbotsim_variant(capsys, tmp_path):
    doc, _ = _run(capsys, ['pso', '--optimizer', 'cmaes', '--iterations', '2',
                           '--out', str(tmp_path / 'm'), *TINY])
    assert doc['optimizer'] == 'cmaes' and 'best_mean' in doc
    assert doc['trials'] == 2 * 3 * 2
    doc, _ = _run(capsys, ['pso', '--preset', 'rugbotsim', '--iterations', '1',
                           '--extra-evals', '1', *TINY])
    assert doc['variant'] == 'rugbotsim' and doc['setting']['sensor'] == 'gamma'
    assert doc['space']['upper'][4] == 500.0
