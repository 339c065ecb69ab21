"""The recorder node in-process, on a private Context: QoS adaptation, sim time, type hashes."""

import time

from builtin_interfaces.msg import Time
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
import yaml

from swarm_analysis import recorder
from swarm_analysis.core import bagio
from swarm_msgs.msg import Arena, Opinion

pytestmark = pytest.mark.ros

BEST_EFFORT = QoSProfile(depth=50, reliability=ReliabilityPolicy.BEST_EFFORT)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
TYPES = ['swarm_msgs/msg/Opinion', 'swarm_msgs/msg/RobotState', 'swarm_msgs/msg/AccelChunk',
         'swarm_msgs/msg/TrialResult', 'swarm_msgs/msg/Arena', 'swarm_msgs/msg/RadioFrame',
         'sensor_msgs/msg/Range', 'geometry_msgs/msg/Twist', 'rosgraph_msgs/msg/Clock',
         'rcl_interfaces/msg/Log']


@pytest.fixture
def ctx():
    c = Context()
    rclpy.init(context=c)
    yield c
    rclpy.try_shutdown(context=c)


def spin_until(executor, pred, timeout=10.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        executor.spin_once(timeout_sec=0.02)
    return pred()


def test_rosbags_type_hash_equals_the_one_rclpy_reports(ctx):
    node = Node('hash_probe', context=ctx, enable_rosout=False)
    try:
        store = bagio.make_typestore(TYPES)
        for i, msgtype in enumerate(TYPES):
            topic = f'/hash_probe_{i}'
            node.create_publisher(recorder.message_class(msgtype), topic, 1)
            (info,) = node.get_publishers_info_by_topic(topic)
            assert store.hash_rihs01(msgtype) == str(info.topic_type_hash), msgtype
    finally:
        node.destroy_node()


def test_recorder_catches_latched_and_best_effort_data_on_sim_time(ctx, tmp_path):
    bag = tmp_path / 'trial'
    pub_node = Node('bag_test_publisher', context=ctx)  # with /rosout
    arena_pub = pub_node.create_publisher(Arena, '/arena', LATCHED)
    opinion_pub = pub_node.create_publisher(Opinion, '/swarm/broadcast', BEST_EFFORT)
    clock_pub = pub_node.create_publisher(Clock, '/clock', 10)
    arena_pub.publish(Arena(size_m=1.0, tiles_per_side=5, vibrating=[1] * 12 + [0] * 13,
                            fill=0.48, seed=11))  # before the recorder exists: latched
    rec = recorder.Recorder('recorder', context=ctx, parameter_overrides=[
        Parameter('output', value=str(bag)), Parameter('all', value=True),
        Parameter('use_sim_time', value=True), Parameter('discovery_period_s', value=0.05),
        Parameter('exclude_topics', Parameter.Type.STRING_ARRAY, ['/parameter_events'])])
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(pub_node)
    ex.add_node(rec)
    try:
        clock_pub.publish(Clock(clock=Time(sec=1000, nanosec=250)))
        assert spin_until(ex, lambda: rec.get_clock().now().nanoseconds == 1000 * 10**9 + 250)
        assert spin_until(ex, lambda: '/swarm/broadcast' in rec.subscribed_topics
                          and opinion_pub.get_subscription_count() > 0)
        assert spin_until(ex, lambda: rec.counts.get('/arena') == 1)
        time.sleep(0.3)  # let the recorder's reader match the writer back
        for seq in range(1, 6):
            opinion_pub.publish(Opinion(sender_id=2, seq=seq, value=seq % 2))
        pub_node.get_logger().info('hello from the test')
        assert spin_until(ex, lambda: rec.counts.get('/swarm/broadcast') == 5
                          and rec.counts.get('/rosout', 0) >= 1)
        assert '/parameter_events' not in rec.subscribed_topics
        counts = rec.close()
    finally:
        rec.close()
        ex.shutdown()
        rec.destroy_node()
        pub_node.destroy_node()
    assert counts['/swarm/broadcast'] == 5 and counts['/arena'] == 1
    recs = list(bagio.read_messages(bag))
    ops = [r for r in recs if r.topic == '/swarm/broadcast']
    assert [r.message.seq for r in ops] == [1, 2, 3, 4, 5]
    assert {r.timestamp_ns for r in ops} == {1000 * 10**9 + 250}  # the /clock time
    (arena,) = [r.message for r in recs if r.topic == '/arena']
    assert (arena.seed, arena.fill, list(arena.vibrating)) == (11, 0.48, [1] * 12 + [0] * 13)
    logs = [r.message for r in recs if r.topic == '/rosout']
    assert 'hello from the test' in [m.msg for m in logs]
    assert 'recorder' not in {m.name for m in logs}  # its own log lines are not recorded
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    meta = {t['topic_metadata']['name']: t['topic_metadata']
            for t in info['topics_with_message_count']}
    (be,) = meta['/swarm/broadcast']['offered_qos_profiles']
    assert (be['reliability'], be['durability']) == ('best_effort', 'volatile')
    (lt,) = meta['/arena']['offered_qos_profiles']
    assert (lt['reliability'], lt['durability']) == ('reliable', 'transient_local')
    store = bagio.make_typestore(['swarm_msgs/msg/Opinion'])
    assert meta['/swarm/broadcast']['type_description_hash'] == \
        store.hash_rihs01('swarm_msgs/msg/Opinion')


def test_recorder_rejects_a_bad_storage_by_name(ctx, tmp_path):
    with pytest.raises(ValueError, match="storage='zip' is not allowed"):
        recorder.Recorder('recorder', context=ctx, parameter_overrides=[
            Parameter('output', value=str(tmp_path / 'b')), Parameter('storage', value='zip')])
    assert not (tmp_path / 'b').exists()
