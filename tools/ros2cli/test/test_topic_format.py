"""ros2 topic echo's YAML and ros2 topic hz's statistics, on message objects (no ROS graph)."""

import argparse

from builtin_interfaces.msg import Time
import numpy as np
import pytest
from std_msgs.msg import Header, String

from ros2cli import verb_topic
import swarm_msgs.msg as msgs


def echo_args(**kw):
    base = dict(full_length=False, truncate_length=128, no_arr=False, no_str=False,
                flow_style=False)
    base.update(kw)
    return argparse.Namespace(**base)


def test_a_message_is_yaml_in_field_order():
    msg = msgs.Opinion(stamp=Time(sec=3, nanosec=5), sender_id=7, seq=2, value=1, kind=2)
    assert verb_topic.message_to_yaml(msg) == (
        'stamp:\n  sec: 3\n  nanosec: 5\nsender_id: 7\nseq: 2\nvalue: 1\nkind: 2\n')


def test_arrays_are_block_lists_and_strings_are_quoted_when_yaml_needs_it():
    msg = msgs.AccelChunk(header=Header(frame_id='imu'), robot_id=4, seq=9,
                          sample_rate_hz=350.0, ax=[1.0, 2.5], ay=[], az=[-9.75])
    assert verb_topic.message_to_yaml(msg) == (
        'header:\n  stamp:\n    sec: 0\n    nanosec: 0\n  frame_id: imu\nrobot_id: 4\nseq: 9\n'
        'sample_rate_hz: 350.0\nax:\n- 1.0\n- 2.5\nay: []\naz:\n- -9.75\n')
    assert verb_topic.message_to_yaml(String(data='Hello World: 1')) == \
        "data: 'Hello World: 1'\n"


def test_long_arrays_and_strings_are_cut_unless_full_length():
    msg = msgs.AccelChunk(ax=[0.5] * 130)
    plain = verb_topic.to_plain(msg)
    assert len(plain['ax']) == 129 and plain['ax'][-1] == '...' and plain['ax'][0] == 0.5
    assert len(verb_topic.to_plain(msg, truncate_length=None)['ax']) == 130
    assert verb_topic.to_plain(String(data='x' * 5), truncate_length=3) == {'data': 'xxx...'}
    assert verb_topic.to_plain(msg, no_arr=True)['ax'] == '<sequence type: float, length: 130>'
    assert verb_topic.to_plain(String(data='abc'), no_str=True) == {'data': '<string length: 3>'}


def test_echo_prints_a_field_or_the_message_then_three_dashes():
    msg = msgs.Opinion(stamp=Time(sec=3, nanosec=5), seq=2)
    args = echo_args()
    assert verb_topic.format_echo(verb_topic.select_field(msg, 'stamp.sec'), args) == '3\n---'
    assert verb_topic.format_echo(verb_topic.select_field(msg, 'stamp'), args) == \
        'sec: 3\nnanosec: 5\n---'
    assert verb_topic.format_echo(msg, echo_args(flow_style=True)).startswith(
        '{stamp: {sec: 3, nanosec: 5}, sender_id: 0')
    with pytest.raises(AttributeError, match="no field 'secs'"):
        verb_topic.select_field(msg, 'stamp.secs')


def seconds_to_ns(ts):
    return [round(t * 1e9) for t in ts]


def test_rate_statistics_are_those_of_the_arrival_periods():
    stats = verb_topic.RateStats()
    times = [0.0, 0.1, 0.2, 0.35, 0.41, 1.0]
    for t in seconds_to_ns(times):
        stats.add(t)
    rate, lo, hi, std, n = stats.summary()
    periods = np.diff(times)
    assert n == 5
    assert rate == pytest.approx(1 / periods.mean(), rel=1e-12)
    assert (lo, hi) == pytest.approx((periods.min(), periods.max()), rel=1e-12)
    assert std == pytest.approx(periods.std(ddof=0), rel=1e-9)


def test_hz_prints_as_ros2_topic_hz():
    # periods 0.1, 0.1, 0.15 s: mean 0.11667 s (8.571 Hz), population std dev 0.0235702 s
    stats = verb_topic.RateStats()
    for t in seconds_to_ns([0.0, 0.1, 0.2, 0.35]):
        stats.add(t)
    assert verb_topic.format_hz(*stats.summary()) == \
        'average rate: 8.571\n\tmin: 0.100s max: 0.150s std dev: 0.02357s window: 3'


def test_the_window_keeps_the_last_periods_and_a_clock_reset_restarts():
    stats = verb_topic.RateStats(window=2)
    for t in seconds_to_ns([0.0, 0.1, 0.2, 0.35]):
        stats.add(t)
    assert stats.periods == seconds_to_ns([0.1, 0.15])
    stats.add(10)  # time went backwards (sim restarted)
    assert stats.periods == [] and stats.summary() is None


def test_a_report_is_due_every_second_of_messages():
    stats = verb_topic.RateStats()
    stats.add(0)
    assert stats.report() is None  # no period yet
    stats.add(10**8)
    assert stats.report() is None  # the first one only starts the count
    stats.add(5 * 10**8)
    assert stats.report() is None
    stats.add(11 * 10**8)
    assert stats.report().startswith('average rate: ')
    assert stats.report() is None
