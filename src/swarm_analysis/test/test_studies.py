"""docs/studies.md tables: means, paired changes and the honest robots' share, by hand."""

import pandas as pd
import pytest

from swarm_analysis.core.studies import markdown, study_table


def _trials():
    rows = []
    for value, times in ((0.0, [100.0, 200.0, 300.0]), (0.1, [110.0, 190.0, 330.0])):
        for j, t in enumerate(times):
            rows.append({'strategy': 'none', 'value': value, 'seed': 1, 'trial': j,
                         'decision_time': t, 'n_correct': 3, 'n_robots': 5, 'n_faulty': 1,
                         'all_decided': t < 300.0})
    return pd.DataFrame(rows)


def test_study_table_by_hand():
    rows = study_table(_trials(), ref_value=0.0)
    assert [r['value'] for r in rows] == [0.0, 0.1]
    a, b = rows
    assert a['decision_time'] == pytest.approx(200.0)
    assert b['decision_time'] == pytest.approx(210.0)
    assert 'change_s' not in a
    assert b['change_s'] == pytest.approx(10.0)          # (10 - 10 + 30) / 3
    lo, hi = b['change_ci']
    assert -10.0 <= lo <= 10.0 <= hi <= 30.0              # resampled paired differences
    assert a['frac_correct'] == pytest.approx(0.75)       # 3 of the 4 honest robots
    assert a['censored'] == pytest.approx(1 / 3) and b['censored'] == pytest.approx(1 / 3)
    text = markdown(rows, 'loss', 0.0)
    assert '| none | 0.1 | 3 | 210.0' in text and '+10.0' in text


def test_unpaired_reference_is_refused():
    t = _trials()
    t.loc[(t['value'] == 0.1) & (t['trial'] == 2), 'trial'] = 7
    with pytest.raises(ValueError, match='same trials'):
        study_table(t, ref_value=0.0)
