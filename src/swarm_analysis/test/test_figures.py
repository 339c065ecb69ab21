"""Tests of swarm_analysis.core.figures: figures from a small results folder (files only)."""

import json

import numpy as np
import pytest

from swarm_analysis.cli import main
from swarm_analysis.core import experiments as ex
from swarm_analysis.core.figures import make_figures


def _trials(rng, strategies, values=(np.nan,)):
    rows = []
    for v in values:
        for s in strategies:
            for j in range(12):
                rows.append({'strategy': s, 'value': v, 'trial': j, 'seed': 1,
                             'decision_time': rng.uniform(200, 900),
                             'accuracy': rng.uniform(0.6, 1.0)})
    return rows


@pytest.fixture
def results(tmp_path):
    """A results folder as the commands write it: compare (+ samples), sweep, optimise."""
    rng = np.random.default_rng(0)
    root = tmp_path / 'results'
    ex.write_results(root / 'compare', {
        'trials': _trials(rng, ('none', 'positive', 'soft')),
        'samples': [{'col': int(c), 'row': int(r)} for c, r in rng.integers(0, 5, (400, 2))]},
        {'kind': 'compare'})
    eta = _trials(rng, ('none', 'positive')) + _trials(rng, ('soft',), (100.0, 1000.0))
    ex.write_results(root / 'eta', {'trials': eta}, {'kind': 'sweep', 'param': 'eta'}, 'csv')
    ex.write_results(root / 'fill', {'trials': _trials(rng, ('none', 'soft'), (0.44, 0.56))},
                     {'kind': 'sweep', 'param': 'fill'})
    hist = []
    names = ['gamma0_ms', 'gamma_ms', 'tau_ms', 'theta_c_mm', 'theta_o']
    for k in range(4):
        for i in range(6):
            row = {'iteration': k, 'particle': i, 'cost': rng.uniform(5, 10),
                   'pbest_cost': 6.0 - k * 0.1 - i * 0.01, 'gbest_cost': 5.0 - k * 0.2}
            row.update({n: rng.uniform(50, 200) for n in names})
            hist.append(row)
    ex.write_results(root / 'pso', {'history': hist},
                     {'kind': 'optimise', 'optimizer': 'pso', 'space': {'names': names},
                      'paper_p_star': {'gamma0_ms': 7565.0, 'theta_o': 85}})
    return root


def test_figures_from_a_results_folder(results, tmp_path):
    out = tmp_path / 'figs'
    made = make_figures(results, out)
    axes = {f.name: f.n_axes for f in made}
    assert axes == {'compare_boxes': 2, 'compare_heatmap': 2, 'eta_boxes': 3, 'fill_boxes': 3,
                    'pso_convergence': 1, 'pso_params': 5}
    for f in made:
        png, pdf = f.paths
        assert png.suffix == '.png' and pdf.suffix == '.pdf'
        assert png.stat().st_size > 2000 and pdf.stat().st_size > 1000
        assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
        assert pdf.read_bytes()[:5] == b'%PDF-'


def test_figures_command(results, tmp_path, capsys):
    out = tmp_path / 'figs2'
    one = results / 'fill'
    assert main(['figures', '--results', str(one), '--out', str(out), '--json']) == 0
    doc = json.loads(capsys.readouterr().out)
    assert [(f['name'], f['axes'], len(f['files'])) for f in doc['figures']] == [
        ('fill_boxes', 3, 2)]
    empty = tmp_path / 'empty'
    empty.mkdir()
    assert main(['figures', '--results', str(empty), '--out', str(out)]) == 2
    assert main(['figures', '--results', str(tmp_path / 'nope'), '--out', str(out)]) == 2


def test_two_workers_draw_the_same_figures(results, tmp_path):
    one = make_figures(results, tmp_path / 'a', workers=1)
    two = make_figures(results, tmp_path / 'b', workers=2)
    assert [(f.name, f.n_axes) for f in one] == [(f.name, f.n_axes) for f in two]
    with pytest.raises(ValueError, match='workers=0'):
        make_figures(results, tmp_path / 'c', workers=0)


def test_outcomes_mark_censored_trials_and_count_correct_robots():
    import pandas as pd

    from swarm_analysis.core.figures import caption, trial_outcomes

    t = pd.DataFrame({
        'strategy': ['none', 'none', 'soft', 'soft'], 'trial': [0, 1, 0, 1], 'seed': 3,
        'preset': 'paper', 'fill_nominal': 0.48, 'robots': 5, 'n_robots': 5, 'eta': 1000.0,
        't_end': 600.0, 'value': np.nan,
        'decision_time': [600.0, 250.0, 420.0, 600.0], 'all_decided': [False, True, True, True],
        'n_correct': [2, 5, 0, 4], 'accuracy': [0.3, 0.9, 0.05, 0.7]})
    o = trial_outcomes(t)
    # the flag, not the time, says censored: trial 1 of soft decided exactly at T_end
    assert o['censored'].tolist() == [True, False, False, False]
    assert o['frac_correct'].tolist() == [0.4, 1.0, 0.0, 0.8]
    assert o['belief_accuracy'].tolist() == [0.3, 0.9, 0.05, 0.7]
    assert caption(t) == ('paper preset, f = 0.48, 5 robots, \u03b7 = 1000, T_end = 600 s, '
                          '2 trials per strategy, seed 3')
    # without the flag, a trial at T_end counts as censored
    o = trial_outcomes(t.drop(columns=['all_decided']))
    assert o['censored'].tolist() == [True, False, False, True]


def test_montage_puts_the_figures_in_a_grid(results, tmp_path):
    from PIL import Image

    from swarm_analysis.core.figures import montage

    made = make_figures(results, tmp_path / 'figs')
    pngs = [f.paths[0] for f in made]
    out = montage(pngs, tmp_path / 'm.png', columns=2, tile_px=300)
    with Image.open(out) as im:
        assert im.width == 600
        heights = []
        for p in pngs:
            with Image.open(p) as f:
                heights.append(round(f.height * 300 / f.width))
        rows = [max(heights[i:i + 2]) for i in range(0, len(heights), 2)]
        assert im.height == sum(rows)
    with pytest.raises(ValueError, match='no figures'):
        montage([], tmp_path / 'n.png')
