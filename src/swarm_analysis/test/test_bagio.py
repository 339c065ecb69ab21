"""bagio without ROS: round trips through rosbags, metadata, repair of killed recordings."""

import os
from pathlib import Path
import struct
import subprocess
import sys
import textwrap

import pytest
from rosbags.interfaces import QosDurability, QosReliability
from rosbags.typesys import get_types_from_msg, get_typestore, Stores
import yaml

from swarm_analysis.core import bagio

OPINION = 'swarm_msgs/msg/Opinion'
ARENA = 'swarm_msgs/msg/Arena'
INF = 2**63 - 1
# what rclpy reports for a best-effort (swarm broadcast) and a latched publisher
BEST_EFFORT = bagio.qos_from_values(history=3, depth=0, reliability=2, durability=2,
                                    deadline_ns=INF, lifespan_ns=INF, liveliness=1,
                                    liveliness_lease_duration_ns=INF)
LATCHED = bagio.qos_from_values(history=3, depth=0, reliability=1, durability=1,
                                deadline_ns=INF, lifespan_ns=INF, liveliness=1,
                                liveliness_lease_duration_ns=INF)
T0 = 1_700_000_000_123_456_789


def opinion_cdr(sec, nanosec, sender_id, seq, value, kind):
    """Opinion in CDR, packed by hand (little-endian header, 4-byte alignment of seq)."""
    return b'\x00\x01\x00\x00' + struct.pack('<iIH2xIBB', sec, nanosec, sender_id, seq, value,
                                             kind)


def installed_msg(msgtype):
    path = bagio.find_interface_file(msgtype)
    assert path is not None, f'{msgtype} not installed: source scripts/env.sh'
    return path.read_text()


@pytest.fixture(scope='module')
def arena_store():
    """A typestore built with rosbags' own API (not bagio's) to serialise an Arena."""
    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(get_types_from_msg(installed_msg(ARENA), ARENA))
    return store


def arena_cdr(store, fill, seed, tiles):
    Arena = store.types[ARENA]
    Header = store.types['std_msgs/msg/Header']
    Time = store.types['builtin_interfaces/msg/Time']
    import numpy as np
    msg = Arena(header=Header(stamp=Time(sec=5, nanosec=0), frame_id='arena'), size_m=1.0,
                tiles_per_side=tiles, vibrating=np.array([1, 0] * 12 + [1], dtype=np.uint8),
                fill=fill, seed=seed)
    return bytes(store.serialize_cdr(msg, ARENA))


def write_trial_bag(path, storage, arena_store, n=12):
    with bagio.BagWriter(path, storage=storage) as w:
        w.add_topic('/swarm/broadcast', OPINION, offered_qos=[BEST_EFFORT])
        w.add_topic('/arena', ARENA, offered_qos=[LATCHED])
        w.add_topic('/never', 'std_msgs/msg/String', offered_qos=[LATCHED])
        w.write('/arena', T0, arena_cdr(arena_store, 0.48, 7, 5))
        for k in range(n):
            w.write('/swarm/broadcast', T0 + (k + 1) * 20_000_000,
                    opinion_cdr(100 + k, 5 * k, 3, k + 1, k % 2, 0))
    return path


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_round_trip_gives_back_every_message_with_its_time(tmp_path, storage, arena_store):
    bag = write_trial_bag(tmp_path / 'trial', storage, arena_store)
    recs = list(bagio.read_messages(bag))
    assert [r.topic for r in recs] == ['/arena'] + ['/swarm/broadcast'] * 12
    assert [r.timestamp_ns for r in recs] == [T0 + k * 20_000_000 for k in range(13)]
    ops = [r.message for r in recs[1:]]
    assert [m.seq for m in ops] == list(range(1, 13))
    assert [m.value for m in ops] == [0, 1] * 6
    assert {m.sender_id for m in ops} == {3}
    assert [(m.stamp.sec, m.stamp.nanosec) for m in ops] == [(100 + k, 5 * k) for k in range(12)]
    arena = recs[0].message
    assert (arena.fill, arena.seed, arena.tiles_per_side, arena.header.frame_id) == \
        (0.48, 7, 5, 'arena')
    assert list(arena.vibrating) == [1, 0] * 12 + [1]
    raw = list(bagio.read_raw(bag, topics=['/swarm/broadcast']))
    assert raw[0].data == opinion_cdr(100, 0, 3, 1, 0, 0)
    assert bagio.topic_counts(bag) == {'/swarm/broadcast': 12, '/arena': 1, '/never': 0}


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_metadata_is_version_9_with_the_offered_qos(tmp_path, storage, arena_store):
    bag = write_trial_bag(tmp_path / 'trial', storage, arena_store)
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['version'] == 9
    assert info['storage_identifier'] == storage
    assert info['relative_file_paths'] == [f'trial{bagio.STORAGE_SUFFIX[storage]}']
    assert info['message_count'] == 13
    assert info['starting_time']['nanoseconds_since_epoch'] == T0
    assert info['duration']['nanoseconds'] == 12 * 20_000_000
    topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    assert {k: t['message_count'] for k, t in topics.items()} == \
        {'/swarm/broadcast': 12, '/arena': 1, '/never': 0}
    (be,) = topics['/swarm/broadcast']['topic_metadata']['offered_qos_profiles']
    assert (be['reliability'], be['durability'], be['history'], be['depth']) == \
        ('best_effort', 'volatile', 'unknown', 0)
    assert be['deadline'] == {'sec': 9223372036, 'nsec': 854775807}  # rmw's infinite
    (lt,) = topics['/arena']['topic_metadata']['offered_qos_profiles']
    assert (lt['reliability'], lt['durability']) == ('reliable', 'transient_local')
    for t in topics.values():
        assert t['topic_metadata']['type_description_hash'].startswith('RIHS01_')
    summary = bagio.bag_summary(bag)
    assert summary.topics[0].offered_qos == (BEST_EFFORT,)
    assert summary.end_ns == T0 + 240_000_000


def test_an_exception_while_recording_still_closes_the_bag(tmp_path):
    with pytest.raises(RuntimeError):
        with bagio.BagWriter(tmp_path / 'b') as w:
            w.add_topic('/swarm/broadcast', OPINION)
            w.write('/swarm/broadcast', 5, opinion_cdr(1, 2, 3, 4, 1, 0))
            raise RuntimeError('crash in the recording loop')
    assert bagio.topic_counts(tmp_path / 'b') == {'/swarm/broadcast': 1}


def test_writer_refuses_an_existing_folder_and_unknown_topics(tmp_path):
    (tmp_path / 'b').mkdir()
    with pytest.raises(FileExistsError, match='already exists'):
        bagio.BagWriter(tmp_path / 'b')
    with bagio.BagWriter(tmp_path / 'c') as w:
        with pytest.raises(bagio.BagError, match='/x was not added'):
            w.write('/x', 1, b'\x00\x01\x00\x00')
        with pytest.raises(bagio.TypeNotFoundError, match='no_such_pkg/msg/Nope'):
            w.add_topic('/y', 'no_such_pkg/msg/Nope')
    with pytest.raises(ValueError, match="storage='rosbag1' is not allowed"):
        bagio.BagWriter(tmp_path / 'd', storage='rosbag1')


def test_types_register_from_msg_files_with_their_dependencies(tmp_path):
    msg = tmp_path / 'share' / 'fake_msgs' / 'msg'
    msg.mkdir(parents=True)
    (msg / 'Inner.msg').write_text('float64 x\nbuiltin_interfaces/Time t\n')
    (msg / 'Outer.msg').write_text('Inner one\nfake_msgs/Inner[] many\nuint8 N=3\n')
    store = get_typestore(Stores.ROS2_JAZZY)
    added = bagio.register_types(store, ['fake_msgs/Outer'], prefixes=[tmp_path])
    assert added == ['fake_msgs/msg/Inner', 'fake_msgs/msg/Outer']
    Outer, Inner = store.types['fake_msgs/msg/Outer'], store.types['fake_msgs/msg/Inner']
    Time = store.types['builtin_interfaces/msg/Time']
    msg_in = Outer(one=Inner(x=2.5, t=Time(sec=1, nanosec=2)),
                   many=[Inner(x=-1.0, t=Time(sec=3, nanosec=4))])
    back = store.deserialize_cdr(store.serialize_cdr(msg_in, 'fake_msgs/msg/Outer'),
                                 'fake_msgs/msg/Outer')
    assert (back.one.x, back.one.t.nanosec, back.many[0].x, back.many[0].t.sec) == \
        (2.5, 2, -1.0, 3)
    with pytest.raises(bagio.TypeNotFoundError, match='share/fake_msgs/msg/Missing.msg'):
        bagio.register_types(store, ['fake_msgs/msg/Missing'], prefixes=[tmp_path])


@pytest.mark.parametrize('text, want', [('std_msgs/String', 'std_msgs/msg/String'),
                                        ('swarm_msgs/msg/Opinion', 'swarm_msgs/msg/Opinion')])
def test_message_types_are_normalised(text, want):
    assert bagio.normalize_msgtype(text) == want


@pytest.mark.parametrize('bad', ['String', 'a/b/c/d', '/x', 'pkg/msg/'])
def test_bad_message_types_are_refused(bad):
    with pytest.raises(ValueError, match='is not valid'):
        bagio.normalize_msgtype(bad)


def q(rel, dur):
    return bagio.qos_from_values(history=1, depth=10, reliability=rel, durability=dur)


R, BE, TL, V = 1, 2, 1, 2


@pytest.mark.parametrize('offers, rel, dur, warns', [
    ([], QosReliability.RELIABLE, QosDurability.VOLATILE, 0),
    ([q(R, V)], QosReliability.RELIABLE, QosDurability.VOLATILE, 0),
    ([q(BE, V), q(BE, V)], QosReliability.BEST_EFFORT, QosDurability.VOLATILE, 0),
    ([q(R, TL)], QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL, 0),
    ([q(R, V), q(BE, V)], QosReliability.BEST_EFFORT, QosDurability.VOLATILE, 1),
    ([q(R, TL), q(R, V)], QosReliability.RELIABLE, QosDurability.VOLATILE, 1),
])
def test_recording_subscription_matches_every_publisher(offers, rel, dur, warns):
    got = bagio.subscription_qos(offers, '/t')
    assert (got.reliability, got.durability, len(got.warnings)) == (rel, dur, warns)


@pytest.mark.parametrize('offers, rel, dur, warns', [
    ([q(BE, V)], QosReliability.BEST_EFFORT, QosDurability.VOLATILE, 0),
    ([q(R, TL), q(R, TL)], QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL, 0),
    ([q(R, TL), q(BE, V)], QosReliability.RELIABLE, QosDurability.VOLATILE, 1),
    ([], QosReliability.RELIABLE, QosDurability.VOLATILE, 0),
])
def test_playback_restores_the_recorded_offer_when_it_is_one(offers, rel, dur, warns):
    got = bagio.playback_qos(offers, '/t')
    assert (got.reliability, got.durability, len(got.warnings)) == (rel, dur, warns)


def test_qos_durations_map_infinite_both_ways():
    assert bagio.qos_time(INF) == (9223372036, 854775807)
    assert bagio.qos_time(1_500_000_000) == (1, 500_000_000)
    assert bagio.qos_time_ns(bagio.QosTime(2147483647, 4294967295)) == INF  # rosbag2 < v9


def test_record_options_select_topics_as_rosbag2_does():
    everything = bagio.RecordOptions(output='b', exclude_topics=('/camera/image_raw',),
                                     exclude_regex='^/robot_[0-9]+/accel$')
    assert everything.wants('/rosout') and everything.wants('/robot_3/state')
    assert not everything.wants('/camera/image_raw')
    assert not everything.wants('/robot_12/accel')
    assert not everything.wants('/_hidden/topic')
    assert bagio.RecordOptions(output='b', include_hidden=True).wants('/_hidden/topic')
    named = bagio.RecordOptions(output='b', topics=('swarm/broadcast', '/_private'),
                                regex='^/robot_1/')
    assert named.topics == ('/swarm/broadcast', '/_private')
    assert named.wants('/swarm/broadcast') and named.wants('/_private')
    assert named.wants('/robot_1/state') and not named.wants('/robot_2/state')
    assert not named.wants('/rosout')
    assert bagio.RecordOptions(output='b', topics=('/a',), all=True).wants('/rosout')


@pytest.mark.parametrize('kwargs, message', [
    (dict(output=''), "output='' is not allowed"),
    (dict(output='b', storage='db'), "storage='db' is not allowed"),
    (dict(output='b', discovery_period_s=0.0), 'discovery_period_s=0.0 is out of range'),
    (dict(output='b', flush_period_s=1e5), 'flush_period_s=100000.0 is out of range'),
    (dict(output='b', exclude_regex='('), "exclude_regex='(' is not a valid"),
    (dict(output='b', topics=('/',)), "topic name '/' is not valid"),
])
def test_record_options_reject_bad_values_by_name(kwargs, message):
    with pytest.raises(ValueError, match=message.replace('(', r'\(')):
        bagio.RecordOptions(**kwargs)


KILLED_WRITER = textwrap.dedent("""
    import os, signal, struct, sys
    from swarm_analysis.core import bagio
    path, storage, flushed, more = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
    big = len(sys.argv) > 5
    w = bagio.BagWriter(path, storage=storage).open()
    w.add_topic('/swarm/broadcast', 'swarm_msgs/msg/Opinion')
    w.set_stats({'topics': {'/swarm/broadcast': {'received': flushed, 'lost': 2}}})
    for seq in range(1, flushed + more + 1):
        data = b'\\x00\\x01\\x00\\x00' + struct.pack('<iIH2xIBB', seq, 0, 3, seq, seq % 2, 0)
        if big and seq > flushed:
            data += bytes(700_000)  # two of these overflow rosbags' 1 MiB chunk
        w.write('/swarm/broadcast', seq * 10**9, data)
        if seq == flushed:
            w.flush()
    os.kill(os.getpid(), signal.SIGKILL)
""")


def run_killed_writer(bag, storage, flushed, more, *extra):
    r = subprocess.run([sys.executable, '-c', KILLED_WRITER, str(bag), storage, str(flushed),
                        str(more), *extra], capture_output=True, text=True, timeout=60)
    assert r.returncode == -9, r.stderr


def mcap_library_read(path):
    """(summary statistics message count, messages) read with the mcap package's reader,
    which knows nothing of rosbags: it seeks to the footer and reads the summary."""
    from mcap.reader import make_reader

    with open(path, 'rb') as fh:
        reader = make_reader(fh)
        stats = reader.get_summary().statistics
        msgs = [(channel.topic, message.log_time, message.data)
                for _schema, channel, message in reader.iter_messages()]
    return stats.message_count, msgs


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_a_killed_recording_keeps_everything_up_to_the_last_flush(tmp_path, storage):
    bag = tmp_path / 'killed'
    run_killed_writer(bag, storage, flushed=20, more=5)
    # readable as it is: no reindex needed
    seqs = [r.message.seq for r in bagio.read_messages(bag)]
    assert seqs == list(range(1, 21))
    summary = bagio.bag_summary(bag)
    assert (summary.message_count, summary.start_ns, summary.duration_ns) == \
        (20, 10**9, 19 * 10**9)
    assert summary.topics[0].type_hash.startswith('RIHS01_')
    assert summary.recorder_stats == {'topics': {'/swarm/broadcast': {'received': 20,
                                                                      'lost': 2}}}
    if storage == 'mcap':
        count, msgs = mcap_library_read(bag / 'killed.mcap')
        assert count == 20 and [m[1] for m in msgs] == [s * 10**9 for s in range(1, 21)]
        assert {m[0] for m in msgs} == {'/swarm/broadcast'}
    report = bagio.reindex(bag)
    assert report.message_count == 20 and report.topics == {'/swarm/broadcast': 20}
    assert not report.rewritten and report.backup is None


def test_killed_between_flushes_after_rosbags_closed_a_chunk_itself(tmp_path):
    """Two 700 kB messages after the flush make rosbags close a chunk on its own (> 1 MiB):
    that chunk stays in memory, so the file on disk is still the complete one of the flush."""
    bag = tmp_path / 'big'
    run_killed_writer(bag, 'mcap', 20, 3, 'big')
    count, msgs = mcap_library_read(bag / 'big.mcap')
    assert count == 20 and len(msgs) == 20
    assert [r.message.seq for r in bagio.read_messages(bag)] == list(range(1, 21))


def test_killed_before_the_first_flush_nothing_reached_the_disk(tmp_path):
    bag = tmp_path / 'early'
    run_killed_writer(bag, 'mcap', flushed=0, more=500)  # rosbags buffers it all in memory
    assert (bag / 'early.mcap').stat().st_size == 0
    with pytest.raises(bagio.BagError, match='is empty: nothing reached the disk'):
        bagio.reindex(bag)
    assert sorted(p.name for p in bag.iterdir()) == ['early.mcap']


def test_a_cut_uncompressed_chunk_gives_back_its_complete_messages(tmp_path):
    # a closed recording of 2 chunks; keep its file up to 3.5 messages into the second one
    full = tmp_path / 'full'
    with bagio.BagWriter(full) as w:
        w.add_topic('/swarm/broadcast', OPINION)
        for seq in range(1, 21):
            w.write('/swarm/broadcast', seq * 10**9, opinion_cdr(seq, 0, 3, seq, seq % 2, 0))
            if seq == 10:
                w.flush()
    data = (full / 'full.mcap').read_bytes()
    # where the second chunk starts, from the summary as the mcap package reads it
    from mcap.reader import make_reader
    with open(full / 'full.mcap', 'rb') as fh:
        chunks = make_reader(fh).get_summary().chunk_indexes
    assert len(chunks) == 2
    size_at_flush = chunks[1].chunk_start_offset
    # MCAP spec: a chunk record starts with opcode (1) + length (8) + start, end, size (3 x 8)
    # + crc (4) + compression string (4 + 0) + records length (8) = 49 bytes; a message record
    # is opcode + length + channel (2) + sequence (4) + log and publish times (2 x 8) + data
    record = 1 + 8 + 2 + 4 + 8 + 8 + len(opinion_cdr(1, 0, 3, 1, 1, 0))
    cut = size_at_flush + 49 + 3 * record + record // 2
    bag = tmp_path / 'cut'
    bag.mkdir()
    (bag / 'cut.mcap').write_bytes(data[:cut])
    report = bagio.reindex(bag, keep_original=False)
    assert report.rewritten and report.backup is None
    assert report.message_count == 13
    assert report.dropped_bytes == record // 2
    assert [r.message.seq for r in bagio.read_messages(bag)] == list(range(1, 14))
    assert sorted(p.name for p in bag.iterdir()) == ['cut.mcap', 'metadata.yaml']


def test_reindex_of_an_intact_bag_rebuilds_the_same_metadata(tmp_path, arena_store):
    bag = write_trial_bag(tmp_path / 'trial', 'mcap', arena_store)
    before = bagio.bag_summary(bag)
    mcap_bytes = (bag / 'trial.mcap').read_bytes()
    (bag / 'metadata.yaml').unlink()
    report = bagio.reindex(bag)
    assert not report.rewritten and report.backup is None
    assert (bag / 'trial.mcap').read_bytes() == mcap_bytes  # only read
    after = bagio.bag_summary(bag)
    for name in ('version', 'storage_id', 'files', 'start_ns', 'duration_ns',
                 'message_count', 'topics'):
        assert getattr(after, name) == getattr(before, name), name


def test_reindex_reports_what_it_cannot_do(tmp_path):
    with pytest.raises(FileNotFoundError):
        bagio.reindex(tmp_path / 'nope')
    (tmp_path / 'empty').mkdir()
    with pytest.raises(bagio.BagError, match='no .mcap or .db3'):
        bagio.reindex(tmp_path / 'empty')
    (tmp_path / 'junk').mkdir()
    (tmp_path / 'junk' / 'junk.mcap').write_bytes(b'not an mcap file')
    with pytest.raises(bagio.BagError, match='not an MCAP file'):
        bagio.reindex(tmp_path / 'junk')


def test_default_bag_name_is_rosbag2s():
    from datetime import datetime
    assert bagio.default_bag_name(datetime(2024, 3, 9, 7, 5, 1)) == 'rosbag2_2024_03_09-07_05_01'


def test_directory_size_counts_the_files_of_the_folder(tmp_path):
    (tmp_path / 'a').write_bytes(b'x' * 1000)
    (tmp_path / 'b').write_bytes(b'y' * 24)
    (tmp_path / 'sub').mkdir()
    assert bagio.directory_size(tmp_path) == 1024
    assert os.path.getsize(tmp_path / 'a') == 1000
    assert isinstance(bagio.ament_prefixes(), list) and all(isinstance(p, Path)
                                                            for p in bagio.ament_prefixes())


def _small_bag(path, n=12):
    with bagio.BagWriter(path) as w:
        w.add_topic('/swarm/broadcast', OPINION)
        for seq in range(1, n + 1):
            w.write('/swarm/broadcast', seq * 10**9, opinion_cdr(seq, 0, 3, seq, seq % 2, 0))
    return path


def test_a_cut_storage_file_is_an_error_naming_the_bag_and_the_repair(tmp_path):
    bag = _small_bag(tmp_path / 'cut')
    mcap = bag / 'cut.mcap'
    os.truncate(mcap, mcap.stat().st_size - 40)               # the footer is gone
    for read in (lambda: list(bagio.read_messages(bag)), lambda: list(bagio.read_raw(bag)),
                 lambda: bagio.topic_counts(bag)):
        with pytest.raises(bagio.BagError, match=rf'{bag}: the storage file is cut or damaged'
                                                 rf'.*ros2 bag reindex {bag}'):
            read()
    assert bagio.reindex(bag).message_count == 12             # the salvage it names works


def test_counts_that_disagree_with_metadata_are_an_error_naming_the_topic(tmp_path):
    bag = _small_bag(tmp_path / 'edited')
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())
    meta['rosbag2_bagfile_information']['topics_with_message_count'][0]['message_count'] = 20
    (bag / 'metadata.yaml').write_text(yaml.safe_dump(meta))
    with pytest.raises(bagio.BagError, match='metadata.yaml says /swarm/broadcast has 20 '
                                             'messages, the storage file holds 12'):
        list(bagio.read_messages(bag))
    # one topic asked for by name: read as it is
    assert len(list(bagio.read_messages(bag, ['/swarm/broadcast']))) == 12
