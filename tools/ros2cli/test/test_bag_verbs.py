"""ros2 bag info|reindex|record argument handling, in-process (no ROS graph needed)."""

import struct
import time

import pytest

from ros2cli import verb_bag
from ros2cli.main import main
from swarm_analysis.core import bagio

T0 = 1_700_000_000_123_456_789  # 2023-11-14 22:13:20.123456789 UTC


def opinion_cdr(seq):
    return b'\x00\x01\x00\x00' + struct.pack('<iIH2xIBB', 1, 2, 3, seq, seq % 2, 0)


@pytest.fixture
def utc(monkeypatch):
    monkeypatch.setenv('TZ', 'UTC')
    time.tzset()
    yield
    monkeypatch.undo()
    time.tzset()


def make_bag(path):
    with bagio.BagWriter(path) as w:
        w.add_topic('/swarm/broadcast', 'swarm_msgs/msg/Opinion')
        w.add_topic('/robot_1/heard', 'swarm_msgs/msg/Opinion')
        for k in range(6):
            w.write('/swarm/broadcast', T0 + k * 500_000_000, opinion_cdr(k + 1))
        w.write('/robot_1/heard', T0 + 1_000_000_000, opinion_cdr(1))
    return path


def test_info_prints_the_fields_rosbag2_prints(tmp_path, utc, capsys):
    bag = make_bag(tmp_path / 'trial')
    size = sum(p.stat().st_size for p in bag.iterdir())
    assert 1024 <= size < 1024**2
    assert main(['bag', 'info', str(bag)]) == 0
    pad = ' ' * 19
    assert capsys.readouterr().out == '\n'.join([
        '',
        'Files:             trial.mcap',
        f'Bag size:          {size / 1024:.1f} KiB',
        'Storage id:        mcap',
        'ROS Distro:        rosbags',
        'Duration:          2.500000000s',
        'Start:             Nov 14 2023 22:13:20.123456789 (1700000000.123456789)',
        'End:               Nov 14 2023 22:13:22.623456789 (1700000002.623456789)',
        'Messages:          7',
        'Topic information: Topic: /robot_1/heard | Type: swarm_msgs/msg/Opinion | Count: 1 | '
        'Serialization Format: cdr',
        pad + 'Topic: /swarm/broadcast | Type: swarm_msgs/msg/Opinion | Count: 6 | '
        'Serialization Format: cdr',
        'Service:           0',
        'Service information: ',
    ]) + '\n'


@pytest.mark.parametrize('size, text', [(0, '0 B'), (1023, '1023 B'), (1024, '1.0 KiB'),
                                        (1536, '1.5 KiB'), (3 * 1024**2, '3.0 MiB'),
                                        (5 * 1024**3, '5.0 GiB'), (2 * 1024**5, '2048.0 TiB')])
def test_file_sizes_are_printed_as_rosbag2_does(size, text):
    assert verb_bag.format_file_size(size) == text


def test_seconds_keep_nanoseconds():
    assert verb_bag.format_seconds(0) == '0.000000000'
    assert verb_bag.format_seconds(12_000_000_007) == '12.000000007'


def test_a_killed_bag_is_refused_by_info_then_repaired_by_reindex(tmp_path, utc, capsys):
    # a storage file without its metadata.yaml (copied away from a live recording after a
    # flush: a complete MCAP file)
    w = bagio.BagWriter(tmp_path / 'live').open()
    w.add_topic('/swarm/broadcast', 'swarm_msgs/msg/Opinion')
    for k in range(8):
        w.write('/swarm/broadcast', T0 + k * 10**8, opinion_cdr(k + 1))
    w.flush()
    killed = tmp_path / 'killed'
    killed.mkdir()
    (killed / 'killed.mcap').write_bytes((tmp_path / 'live' / 'live.mcap').read_bytes())
    w.close()
    assert main(['bag', 'info', str(killed)]) == 1
    assert f'ros2 bag reindex {killed}' in capsys.readouterr().err
    assert main(['bag', 'reindex', str(killed), 'sqlite3']) == 1
    assert 'holds mcap storage' in capsys.readouterr().err
    assert main(['bag', 'reindex', str(killed)]) == 0
    out = capsys.readouterr().out
    assert '8 messages on 1 topics' in out and 'salvaged' not in out
    assert main(['bag', 'info', str(killed)]) == 0
    assert 'Messages:          8\n' in capsys.readouterr().out
    assert [r.message.seq for r in bagio.read_messages(killed)] == list(range(1, 9))


def test_record_needs_something_to_record(capsys):
    assert main(['bag', 'record']) == 2
    assert 'Must specify topic(s), --all or --regex' in capsys.readouterr().err


def test_record_refuses_an_existing_output(tmp_path, capsys):
    assert main(['bag', 'record', '-a', '-o', str(tmp_path)]) == 1
    assert 'already exists' in capsys.readouterr().err


def test_play_refuses_bad_arguments(tmp_path, capsys):
    assert main(['bag', 'play', str(tmp_path / 'nope')]) == 1
    assert 'not a bag folder' in capsys.readouterr().err
    assert main(['bag', 'play', str(tmp_path), '-r', '0']) == 2
    assert '--rate=0.0 is out of range' in capsys.readouterr().err


def test_playback_offsets_scale_bag_time_by_the_rate():
    assert verb_bag.wall_offsets([T0, T0 + 10**9, T0 + 3 * 10**9], T0, 2.0) == [0.0, 0.5, 1.5]


def test_help_lists_the_bag_and_topic_verbs(capsys):
    with pytest.raises(SystemExit) as exc:
        main(['--help'])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert 'ros2 bag record|info|play|reindex' in out and 'ros2 topic list|echo|hz' in out
