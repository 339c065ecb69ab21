"""System tier: ros2 bag record / info / play / reindex on a live talker, processes as users run.

The bags are checked with rosbags directly (not with swarm_analysis' reader); the replay goes to
the project's opinion_listener and must deliver what the talker sent.
"""

import json
import os
from pathlib import Path
import signal
import subprocess

from procs import wait_until
import pytest
from rosbags.highlevel import AnyReader
import yaml

from swarm_analysis.core import bagio

pytestmark = pytest.mark.system


def start_talker(procs, ros2_cmd, count, sender_id):
    return procs.start([ros2_cmd, 'run', 'swarm_robot', 'opinion_talker', '--ros-args',
                        '-p', f'count:={count}', '-p', 'rate_hz:=50.0',
                        '-p', f'sender_id:={sender_id}', '-p', 'wait_s:=30.0'])


def messages_on_disk(bag: Path) -> int:
    """Messages the recorder has made durable so far (a tolerant scan of the live MCAP file)."""
    path = bag / f'{bag.name}.mcap'
    data = path.read_bytes() if path.exists() else b''
    if len(data) < 8:
        return 0
    return sum(isinstance(r, bagio.McapMessage) for r in bagio.McapScan(data))


def read_with_rosbags(bag: Path):
    with AnyReader([bag]) as reader:
        topics = {c.topic: c.msgtype for c in reader.connections}
        msgs = [(c.topic, ts, reader.deserialize(raw, c.msgtype))
                for c, ts, raw in reader.messages()]
    return topics, msgs


def run(cmd, **kw):
    return subprocess.run(cmd, capture_output=True, text=True, timeout=60, **kw)


def test_record_then_info_then_play_to_a_listener(procs, ros2_cmd, tmp_path):
    count = 50
    bag = tmp_path / 'trial'
    rec = procs.start([ros2_cmd, 'bag', 'record', '/swarm/broadcast', '-o', str(bag)])
    talker = start_talker(procs, ros2_cmd, count, sender_id=4)
    _out, err = talker.communicate(timeout=60)
    assert talker.returncode == 0, err
    assert wait_until(lambda: messages_on_disk(bag) == count, timeout=15), rec.stderr
    procs.stop(rec)  # SIGINT, as Ctrl-C
    rec_err = rec.stderr.read()
    assert rec.returncode == 0, rec_err
    assert f'Recording stopped: {count} messages on 1 topics' in rec_err

    topics, msgs = read_with_rosbags(bag)
    assert topics == {'/swarm/broadcast': 'swarm_msgs/msg/Opinion'}
    assert [m.seq for _t, _ts, m in msgs] == list(range(1, count + 1))
    assert [m.value for _t, _ts, m in msgs] == [[0, 1, 1, 0][i % 4] for i in range(count)]
    assert [ts for _t, ts, _m in msgs] == sorted(ts for _t, ts, _m in msgs)
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert (info['version'], info['storage_identifier'], info['message_count']) == \
        (9, 'mcap', count)
    (topic,) = info['topics_with_message_count']
    (offer,) = topic['topic_metadata']['offered_qos_profiles']  # one publisher: the talker
    assert (offer['reliability'], offer['durability']) == ('best_effort', 'volatile')

    shown = run([ros2_cmd, 'bag', 'info', str(bag)])
    assert shown.returncode == 0, shown.stderr
    lines = shown.stdout.splitlines()
    assert 'Storage id:        mcap' in lines and f'Messages:          {count}' in lines
    assert (f'Topic information: Topic: /swarm/broadcast | Type: swarm_msgs/msg/Opinion | '
            f'Count: {count} | Serialization Format: cdr') in lines

    listener = procs.start([ros2_cmd, 'run', 'swarm_robot', 'opinion_listener', '--ros-args',
                            '-p', f'count:={count}', '-p', 'timeout_s:=40.0'])
    played = run([ros2_cmd, 'bag', 'play', str(bag), '--wait-for-subscribers', '30'])
    assert played.returncode == 0, played.stderr
    out, err = listener.communicate(timeout=60)
    assert listener.returncode == 0, err
    heard = [json.loads(line) for line in out.splitlines() if line.startswith('{')]
    sent = [{'sender_id': m.sender_id, 'seq': m.seq, 'value': m.value, 'kind': m.kind,
             'stamp': m.stamp.sec + m.stamp.nanosec * 1e-9} for _t, _ts, m in msgs]
    assert heard == sent  # the recorded bytes, replayed unchanged and in order


def test_a_recording_killed_with_sigkill_opens_in_an_independent_mcap_reader(procs, ros2_cmd,
                                                                             tmp_path):
    """SIGKILL after a flush: the MCAP file is complete as it is (summary, footer), the folder
    has its metadata.yaml: the mcap package's reader, rosbags and ros2 bag info open it."""
    from mcap.reader import make_reader

    count = 30
    bag = tmp_path / 'killed'
    rec = procs.start([ros2_cmd, 'bag', 'record', '-a', '--exclude-regex',
                       '^/(rosout|parameter_events)$', '-o', str(bag), '--flush-period', '0.2',
                       '-s', 'mcap'])
    talker = start_talker(procs, ros2_cmd, count, sender_id=9)
    _out, err = talker.communicate(timeout=60)
    assert talker.returncode == 0, err
    # generous: a flush every 0.2 s, on a busy machine the writer thread may wait seconds
    assert wait_until(lambda: messages_on_disk(bag) == count, timeout=60)
    os.killpg(rec.pid, signal.SIGKILL)
    rec.wait(10)
    assert rec.returncode == -signal.SIGKILL

    with open(bag / 'killed.mcap', 'rb') as fh:
        reader = make_reader(fh)
        assert reader.get_summary().statistics.message_count == count
        seen = [(c.topic, s.name) for s, c, _m in reader.iter_messages()]
    assert seen == [('/swarm/broadcast', 'swarm_msgs/msg/Opinion')] * count
    topics, msgs = read_with_rosbags(bag)
    assert topics == {'/swarm/broadcast': 'swarm_msgs/msg/Opinion'}
    assert [m.seq for _t, _ts, m in msgs] == list(range(1, count + 1))
    assert {m.sender_id for _t, _ts, m in msgs} == {9}
    shown = run([ros2_cmd, 'bag', 'info', str(bag)])
    assert shown.returncode == 0 and f'Messages:          {count}' in shown.stdout.splitlines()
    assert (f'Recorder counts:   Topic: /swarm/broadcast | Received: {count} | Lost: 0 | '
            'Publishers: 1') in shown.stdout
