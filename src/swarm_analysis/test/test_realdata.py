"""Tests of swarm_analysis.core.realdata (record type, readers)."""

import hashlib
from pathlib import Path
import re

import numpy as np
import pytest

from swarm_analysis.core.data import real_calibration_dir, repo_root
from swarm_analysis.core.realdata import (
    concat,
    json_safe,
    load_records,
    read_real_csv,
    read_records,
    read_world,
    SampleRecords,
    vibrating,
    write_records,
)

DATA = real_calibration_dir()

HEADER = (',Timestamp,ROV Number,Marker ID,X Meter,Y Meter,Energy,Alpha,Beta,Belief,d_f,'
          'Swarm Send,Swarm Recv,Collision Time,Sense Time\n')
ROWS = [
    '0,0.0,3,6.0,0.25,0.70,None,None,None,None,None,None,None,None,None',
    '1,0.0,1,10.0,0.31,0.32,None,None,None,None,None,None,None,None,None',
    '2,4.51,2,11.0,0.78,0.55,0.735,1,2,0.75,2,0,0,191,1004',
    '3,4.74,1,10.0,0.29,0.19,1.423,1,2,0.75,2,0,0,197,1003',
    '4,4.97,3,6.0,0.05,0.95,3.5,2,1,0.25,2,0,0,210,1003',
    '5,7.44,1,10.0,0.26,0.11,None,None,None,None,None,None,None,None,None',
    '6,7.67,1,10.0,0.26,0.11,0.556,2,5,None,2,1,3,197,2008',
]


@pytest.fixture
def real_csv(tmp_path):
    p = tmp_path / 'RUN_A.csv'
    p.write_text(HEADER + '\n'.join(ROWS) + '\n')
    return p


def test_read_real_csv_keeps_samples_and_handles_none(real_csv):
    rec = read_real_csv(real_csv)
    assert len(rec) == 4
    assert rec.run_names == ('RUN_A',)
    # sorted by robot then time
    assert rec.robot.tolist() == [1, 1, 2, 3]
    np.testing.assert_allclose(rec.t, [4.74, 7.67, 4.51, 4.97])
    np.testing.assert_allclose(rec.energy, [1.423, 0.556, 0.735, 3.5])
    assert np.isnan(rec.belief[1]) and rec.belief[0] == 0.75
    assert rec.obs.tolist() == [-1, -1, -1, -1]
    # tiles by hand: (0.29, 0.19) -> col 1, row 4; (0.78, 0.55) -> col 3, row 2;
    # (0.05, 0.95) -> col 0, row 0
    assert rec.col.tolist() == [1, 1, 3, 0]
    assert rec.row.tolist() == [4, 4, 2, 0]


def test_record_files_round_trip(real_csv, tmp_path):
    rec = concat([read_real_csv(real_csv), read_real_csv(real_csv, run_name='B')])
    assert rec.run_names == ('RUN_A', 'B') and rec.run.tolist() == [0] * 4 + [1] * 4
    for name in ('r.csv', 'r.parquet'):
        p = write_records(rec, tmp_path / name)
        back = load_records(p)
        assert back.run_names == rec.run_names
        for c in ('run', 'robot', 'col', 'row', 'obs'):
            assert np.array_equal(getattr(back, c), getattr(rec, c)), c
        for c in ('t', 'x', 'y', 'energy', 'alpha', 'beta', 'belief'):
            np.testing.assert_array_equal(getattr(back, c), getattr(rec, c))
    # the same file twice keeps two distinguishable runs
    twice = concat([read_real_csv(real_csv), read_real_csv(real_csv)])
    assert twice.run_names == ('RUN_A', 'RUN_A#2')


def test_from_columns_and_select():
    rec = SampleRecords.from_columns(run=[0, 0, 1], robot=[0, 1, 0], t=[1.0, 2.0, 3.0],
                                     x=[0.1, 0.5, 0.95], y=[0.1, 0.5, 0.95], obs=[1, 0, 1],
                                     run_names=('trial0', 'trial1'))
    assert rec.col.tolist() == [0, 2, 4] and rec.row.tolist() == [4, 2, 0]
    assert np.all(np.isnan(rec.energy))
    sub = rec.select(rec.run == 1)
    assert len(sub) == 1 and sub.run_names == ('trial0', 'trial1')
    assert [n for n, _ in rec.runs()] == ['trial0', 'trial1']
    with pytest.raises(ValueError, match='column robot has 2 entries'):
        SampleRecords.from_columns(robot=[0, 1], t=[1.0, 2.0, 3.0], x=[0, 0, 0], y=[0, 0, 0])


def test_load_records_rejects_unknown(tmp_path):
    (tmp_path / 'bag').mkdir()
    (tmp_path / 'bag' / 'metadata.yaml').write_text('rosbag2_bagfile_information: {}\n')
    with pytest.raises(ValueError, match='not a readable rosbag2 folder'):
        load_records(tmp_path / 'bag')
    other = tmp_path / 'other.csv'
    other.write_text('a,b\n1,2\n')
    with pytest.raises(ValueError, match='neither'):
        load_records(other)
    with pytest.raises(FileNotFoundError):
        load_records(tmp_path / 'missing.csv')
    with pytest.raises(ValueError, match='unknown record file type'):
        write_records(SampleRecords.from_columns(robot=[0], t=[0], x=[0], y=[0]),
                      tmp_path / 'x.txt')
    assert read_records  # the explicit reader is public too


def test_read_world(tmp_path):
    p = tmp_path / 'w.txt'
    p.write_text('1,0\n\n3,4 # note\n# -1\n')
    w = read_world(p)
    assert w.sum() == 2 and w[0, 1] and w[4, 3]
    p.write_text('5,0\n')
    with pytest.raises(ValueError, match='out of range'):
        read_world(p)
    p.write_text('1;0\n')
    with pytest.raises(ValueError, match='expected'):
        read_world(p)


def test_json_safe():
    d = json_safe({'a': float('nan'), 'b': [np.inf, np.int64(3)], 'c': np.array([1.5])})
    assert d == {'a': None, 'b': [None, 3], 'c': [1.5]}


# sizes and sha256 of the upstream files (data/real-calibration/README.md)
RECORDED = {
    'CAL_1.csv': (2874768, '20841edb003f9f87dd639ff7202d4fdbc5fba9cc6c8f9cf522f2a0cfec0bf77e'),
    'CAL_2.csv': (2873715, '59f1463d7c0a7510b8b215c529dafd845d54960d0f48868091560a63b1a007da'),
    'world.txt': (53, '9fc6f7851ca22376d777e8c1612967fe05306dce71e0b3482ac401572c75708e'),
}


def test_real_calibration_files_are_the_recorded_ones():
    assert DATA == real_calibration_dir()
    assert DATA.relative_to(repo_root()) == Path('data/real-calibration')
    for name, (size, digest) in RECORDED.items():
        blob = (DATA / name).read_bytes()
        assert (len(blob), hashlib.sha256(blob).hexdigest()) == (size, digest), name
    readme = (DATA / 'README.md').read_text()
    assert 'ThiemenSiemensmaRUG/RugBotSim' in readme and 'd6c9bae' in readme
    assert '## Licence' in readme


def test_missing_real_data_is_an_error_naming_the_files(tmp_path, monkeypatch):
    (tmp_path / 'CAL_1.csv').write_text('')
    monkeypatch.setenv('SWARM_REAL_CALIBRATION_DIR', str(tmp_path))
    with pytest.raises(FileNotFoundError, match=r'CAL_2\.csv, world\.txt not in'):
        real_calibration_dir()


def test_real_files_read():
    w = read_world(DATA / 'world.txt')
    assert w.sum() == 12
    rec = concat([read_real_csv(DATA / 'CAL_1.csv'), read_real_csv(DATA / 'CAL_2.csv')])
    assert len(rec) == 3608  # rows with an Energy value: 1798 + 1810
    assert sorted(set(rec.robot.tolist())) == [1, 2, 3, 4, 5]
    assert np.all(np.isfinite(rec.energy))
    assert vibrating(rec, w).sum() == 1684


def _real_excerpt(tmp_path, n_lines=400):
    """The first n_lines lines of CAL_1.csv (header included), as a file of its own."""
    lines = (DATA / 'CAL_1.csv').read_text().splitlines(keepends=True)[:n_lines]
    path = tmp_path / 'excerpt.csv'
    path.write_text(''.join(lines))
    return path, lines


def test_a_real_csv_cut_in_the_middle_of_a_row_names_the_line(tmp_path):
    path, lines = _real_excerpt(tmp_path)
    assert len(read_real_csv(path)) == sum(',None,' not in x for x in lines[1:])
    text = ''.join(lines)
    cut = text.index(',', len(''.join(lines[:200])) + 20)   # inside line 201, after a comma
    path.write_text(text[:cut])
    with pytest.raises(ValueError, match=r'excerpt\.csv:201: \d+ field\(s\), the header has 15'):
        read_real_csv(path)
    path.write_text(text[:-3])                                # inside the last field
    with pytest.raises(ValueError, match=r'excerpt\.csv:400: the last line has no line end'):
        read_real_csv(path)


@pytest.mark.parametrize('column,value,message', [
    ('X Meter', 'abc', "X Meter='abc' is not a number"),
    ('X Meter', '7.5', "X Meter='7.5' is not a number in"),
    ('ROV Number', '2.5', "ROV Number='2.5' is not an integer"),
    ('Timestamp', '-1.0', "Timestamp='-1.0' is not a number in"),
])
def test_a_bad_value_in_a_real_csv_names_its_line(tmp_path, column, value, message):
    path, lines = _real_excerpt(tmp_path)
    header = lines[0].rstrip('\n').split(',')
    row = lines[150].rstrip('\n').split(',')
    row[header.index(column)] = value
    lines[150] = ','.join(row) + '\n'
    path.write_text(''.join(lines))
    with pytest.raises(ValueError, match=rf'excerpt\.csv:151: {re.escape(message)}'):
        read_real_csv(path)


def test_calibrate_threshold_refuses_a_cut_csv_naming_the_line(tmp_path, capsys):
    from swarm_analysis.cli import main

    path, lines = _real_excerpt(tmp_path, 3000)
    text = ''.join(lines)
    path.write_text(text[:len(text) // 2])
    line = text[:len(text) // 2].count('\n') + 1
    assert main(['calibrate-threshold', '--data', str(path), '--world',
                 str(DATA / 'world.txt'), '--json']) == 2
    assert f'excerpt.csv:{line}:' in capsys.readouterr().err
