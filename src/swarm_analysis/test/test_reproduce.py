"""The miniature of ``swarm-analysis reproduce`` (--budget small): every stage, every file."""

import json

import pandas as pd
import pytest

from swarm_analysis.cli import main
from swarm_analysis.core.report import Budget, BUDGETS, experiment_settings, write_report


@pytest.fixture(scope='module')
def mini(tmp_path_factory):
    out = tmp_path_factory.mktemp('reproduce') / 'mini'
    assert main(['reproduce', '--budget', 'small', '--out', str(out), '--no-progress',
                 '--workers', '2', '--json']) == 0
    return out


def test_every_stage_wrote_its_results(mini):
    timing = json.loads((mini / 'timing.json').read_text())
    for p in ('paper', 'rugbotsim'):
        for stage in ('pso', 'cmaes', 'validation', 'experiments'):
            assert timing['stages'][f'{p}/{stage}']['wall_s'] >= 0.0
        for sub in ('pso', 'cmaes', 'validation', 'eta', 'fill', 'compare'):
            assert (mini / p / sub / 'summary.json').exists(), (p, sub)
        val = json.loads((mini / p / 'validation' / 'summary.json').read_text())
        assert set(val['candidates']) == {'pso', 'cmaes', 'cmaes_mean', 'preset', 'P0'}
        assert 'pso_vs_cmaes' in val
        eta = json.loads((mini / p / 'eta' / 'summary.json').read_text())
        assert len(eta['results']) == 2 + 5
        fill = json.loads((mini / p / 'fill' / 'summary.json').read_text())
        assert sorted({r['value'] for r in fill['results'].values()}) == [0.44, 0.48, 0.52,
                                                                        0.56]
    # u-, u+, u^s at f = 0.48 are shared by the three experiments: 16 distinct settings
    assert len(experiment_settings('paper', BUDGETS['small'], {})[3]) == 16
    assert timing['stages']['paper/experiments']['trials'] == 16 * 4


def test_figures_and_report(mini):
    figs = {p.stem for p in (mini / 'figures').glob('*.png')}
    for p in ('paper', 'rugbotsim'):
        for name in ('pso_convergence', 'pso_params', 'cmaes_convergence', 'compare_boxes',
                     'compare_heatmap', 'eta_boxes', 'fill_boxes'):
            assert f'{p}_{name}' in figs
            assert (mini / 'figures' / f'{p}_{name}.pdf').stat().st_size > 0
    text = (mini / 'report.md').read_text()
    for needle in ('## Where the time goes', '## Preset `paper`', '## Preset `rugbotsim`',
                   'PSO vs CMA-ES', 'swarm-analysis reproduce --budget small'):
        assert needle in text, needle
    # the headline rows hold our changes: recomputed here from the per-trial table with pandas
    # (relative change of the mean over the trials, u^s against u+ and u-)
    for p in ('paper', 'rugbotsim'):
        trials = pd.read_parquet(mini / p / 'compare' / 'trials.parquet')
        means = trials.groupby('strategy')[['decision_time', 'accuracy']].mean()
        section = text[text.index(f'## Preset `{p}`'):]
        section = section[section.index('### Headline'):]
        for ref, name in (('positive', 'u+'), ('none', 'u-')):
            pct = 100 * (means.loc['soft'] / means.loc[ref] - 1)
            row = next(line for line in section.splitlines() if line.startswith(f'| {name} |'))
            cells = [c.strip() for c in row.split('|')[1:-1]]
            assert cells[1].startswith(f'{pct["decision_time"]:+.2f} % ['), (p, row)
            assert cells[3].startswith(f'{pct["accuracy"]:+.2f} % ['), (p, row)
    # the report is made from the files alone
    (mini / 'report.md').unlink()
    write_report(mini)
    assert (mini / 'report.md').read_text() == text


def test_budgets_and_their_validation(capsys):
    b = BUDGETS['full']
    assert (b.trials, b.validation_trials, b.t_end, b.dt) == (100, 100, 1200.0, 0.05)
    assert b.pso_params('paper').trials_per_iteration == 30 * 16
    assert b.pso_params('rugbotsim').trials_per_iteration == 25 * 10 + 5 * 10
    small = BUDGETS['small'].pso_params('paper')
    assert small.extra_evals == 0                     # the paper's scheme has none
    assert BUDGETS['small'].pso_params('rugbotsim').n_extra_particles == 1
    with pytest.raises(ValueError, match='trials=1 is out of range'):
        Budget(trials=1)
    assert main(['reproduce', '--budget', 'small', '--trials', '1', '--out', '/nonexistent']) == 2
    assert 'trials=1 is out of range' in capsys.readouterr().err
