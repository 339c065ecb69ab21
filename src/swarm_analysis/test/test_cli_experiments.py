"""Tests of ``swarm-analysis run``, ``compare`` and ``sweep`` (in-process, tiny budgets)."""

import json

import pandas as pd
import pytest

from swarm_analysis.cli import main

TINY = ['--trials', '3', '--t-end', '100', '--dt', '0.1', '--no-progress', '--workers', '2']


def _json(capsys, argv):
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def _without_wall(doc):
    return {k: v for k, v in doc.items() if k != 'wall_s'}


def test_run_json_fields_and_reproducible(capsys, tmp_path):
    argv = ['run', '--strategy', 'soft', '--eta', '500', '--fill', '0.44', '--seed', '3',
            '--json', *TINY]
    a = _json(capsys, argv + ['--out', str(tmp_path / 'r'), '--samples'])
    for key in ('mean', 'median', 'std', 'p90'):
        assert key in a['decision_time']
    assert {'accuracy', 'undecided_fraction', 'correct_fraction', 'seed', 'parameters',
            'code_version', 'wall_s'} <= set(a)
    assert a['seed'] == 3 and a['parameters']['eta'] == 500.0
    assert a['parameters']['tau_ms'] == 2025.0          # P* without --params
    assert a['setting']['fill'] == 0.44 and a['decision_time']['n'] == 3
    b = _json(capsys, argv)
    assert _without_wall(a) == _without_wall(b)
    trials = pd.read_parquet(tmp_path / 'r' / 'trials.parquet')
    assert len(trials) == 3 and set(trials['strategy']) == {'soft'}
    assert trials['decision_time'].mean() == pytest.approx(a['decision_time']['mean'])
    assert len(pd.read_parquet(tmp_path / 'r' / 'robots.parquet')) == 15
    assert len(pd.read_parquet(tmp_path / 'r' / 'samples.parquet')) > 0
    on_disk = json.loads((tmp_path / 'r' / 'summary.json').read_text())
    assert on_disk['files']['trials'] == 'trials.parquet'


def test_a_params_files_strategy_is_kept_unless_one_is_typed(capsys, tmp_path):
    """--params with ``strategy: positive`` runs u+ (the command's default soft does not
    replace it); --strategy given on the command line wins; the records are those of the
    strategy run (u+ and u- differ on these seeds)."""
    f = tmp_path / 'p.yaml'
    f.write_text('strategy: positive\n')
    budget = ['--trials', '6', '--t-end', '1200', '--dt', '0.1', '--no-progress', '--workers',
              '2']
    from_file = _json(capsys, ['run', '--params', str(f), '--json', *budget])
    typed = _json(capsys, ['run', '--params', str(f), '--strategy', 'none', '--json', *budget])
    plain_pos = _json(capsys, ['run', '--strategy', 'positive', '--json', *budget])
    plain_none = _json(capsys, ['run', '--strategy', 'none', '--json', *budget])
    assert from_file['setting']['strategy'] == 'positive'
    assert typed['setting']['strategy'] == 'none'
    assert from_file['decision_time']['mean'] == plain_pos['decision_time']['mean']
    assert typed['decision_time']['mean'] == plain_none['decision_time']['mean']
    assert plain_pos['decision_time']['mean'] != plain_none['decision_time']['mean']
    assert plain_pos['undecided_fraction'] == 0.0
    # no file, no --strategy: the command's default (soft for run)
    assert _json(capsys, ['run', '--json', *TINY])['setting']['strategy'] == 'soft'


def test_compare_keyed_by_strategy_with_changes(capsys, tmp_path):
    doc = _json(capsys, ['compare', '--json', '--format', 'csv', '--out', str(tmp_path / 'c'),
                         *TINY])
    assert {'none', 'positive', 'soft'} <= set(doc)
    ch = doc['soft']['change_vs']['positive']['decision_time']
    assert set(ch) >= {'pct', 'pct_ci', 'diff', 'diff_ci'}
    m_s, m_p = doc['soft']['decision_time']['mean'], doc['positive']['decision_time']['mean']
    assert ch['pct'] == pytest.approx(100.0 * (m_s - m_p) / m_p)
    df = pd.read_csv(tmp_path / 'c' / 'trials.csv')
    assert sorted(df.groupby('strategy')['trial'].apply(list).tolist()) == [[0, 1, 2]] * 3


@pytest.mark.parametrize('param,values,labels', [
    ('eta', ['100', '1000'], ['none', 'positive', 'soft@eta=100', 'soft@eta=1000']),
    ('loss', ['0', '0.5'], ['none@loss=0', 'soft@loss=0', 'none@loss=0.5', 'soft@loss=0.5']),
])
def test_sweep(capsys, param, values, labels):
    doc = _json(capsys, ['sweep', param, '--values', *values, '--strategies', 'none', 'soft',
                         '--json', *TINY])
    assert list(doc['results']) == labels
    soft = doc['results'][labels[-1]]
    assert 'none' in soft['change_vs']


def test_study_sweeps_take_their_options(capsys):
    # docs/studies.md: the options land in the setting and in the records (2 fixed-1 robots
    # of 5 at f = 0.48: every honest robot decides 1, the wrong answer, in each of the 1000
    # trials of the study)
    doc = _json(capsys, ['sweep', 'faulty', '--values', '0', '2', '--fault', 'fixed1',
                         '--strategies', 'none', '--json', *TINY[:2], '--t-end', '600',
                         '--no-progress', '--workers', '2'])
    assert list(doc['results']) == ['none@faulty=0', 'none@faulty=2']
    assert doc['setting']['fault'] == 'fixed1'
    assert doc['results']['none@faulty=2']['correct_fraction'] == 0.0
    doc = _json(capsys, ['sweep', 'track', '--values', '0', '30', '--fill', '0.4',
                         '--fill-after', '0.6', '--t-change', '50', '--burst-s', '5', '--loss',
                         '0.1', '--strategies', 'none', '--json', *TINY])
    assert doc['setting']['fill_after'] == 0.6 and doc['setting']['burst_s'] == 5.0
    assert main(['sweep', 'loss', '--burst-s', '-1', *TINY]) == 2
    assert '--burst-s -1.0 is out of range' in capsys.readouterr().err


def test_errors_exit_2(capsys):
    assert main(['run', '--trials', '0']) == 2
    assert 'out of range' in capsys.readouterr().err
    assert main(['run', '--loss', '2', *TINY]) == 2
    assert capsys.readouterr().err == ("swarm-analysis run: error: argument --loss: '2' is not "
                                       'allowed: must be in [0, 1]\n')
    assert main(['run', '--robots']) == 2
    assert capsys.readouterr().err == ('swarm-analysis run: error: argument --robots: expected '
                                       'one argument\n')
