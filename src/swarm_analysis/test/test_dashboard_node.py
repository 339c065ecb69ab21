"""dashboard node in-process: topics in, markers and the page's state out, malformed counted."""

import json
import math
import time
import urllib.request

from geometry_msgs.msg import Pose, PoseArray
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from visualization_msgs.msg import MarkerArray

from swarm_analysis.dashboard import Dashboard
from swarm_msgs.msg import Arena, RobotState
from swarm_robot import qos

pytestmark = pytest.mark.ros
DEADLINE_S = 30.0


@pytest.fixture
def graph():
    ctx = Context()
    rclpy.init(context=ctx)
    node = Dashboard(context=ctx, parameter_overrides=[
        Parameter('n_robots', value=2), Parameter('http_port', value=0),
        Parameter('use_sim_time', value=False)])
    peer = rclpy.create_node('peer', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    ex.add_node(peer)
    yield node, peer, ex
    ex.shutdown()
    node.server.stop()
    peer.destroy_node()
    node.destroy_node()
    rclpy.try_shutdown(context=ctx)


def spin_until(ex, pred):
    end = time.monotonic() + DEADLINE_S
    while time.monotonic() < end and not pred():
        ex.spin_once(timeout_sec=0.05)
    return pred()


def test_markers_state_and_malformed(graph):
    node, peer, ex = graph
    got = {'arena': [], 'robots': []}
    peer.create_subscription(MarkerArray, '/viz/arena', got['arena'].append, qos.LATCHED)
    peer.create_subscription(MarkerArray, '/viz/robots', got['robots'].append, qos.STATE)
    arena_pub = peer.create_publisher(Arena, '/arena', qos.LATCHED)
    poses_pub = peer.create_publisher(PoseArray, '/sim/poses', qos.STATE)
    state_pub = peer.create_publisher(RobotState, '/robot_2/state', qos.STATE)
    assert spin_until(ex, lambda: poses_pub.get_subscription_count() == 1
                      and state_pub.get_subscription_count() == 1
                      and node.robots_pub.get_subscription_count() == 1)
    arena_pub.publish(Arena(size_m=1.0, tiles_per_side=2, vibrating=[1, 0, 0, 1], fill=0.5))
    st = RobotState(robot_id=2, belief=0.0, decision=1, decision_time=3.0)
    st.header.stamp.sec = 3
    state_pub.publish(st)
    state_pub.publish(RobotState(robot_id=1))          # on /robot_2/state: malformed
    assert spin_until(ex, lambda: node.malformed == 1 and 2 in node.view.states)
    arr = PoseArray()
    arr.header.stamp.sec = 4
    for x, y, yaw in ((0.25, 0.75, 0.0), (0.6, 0.2, math.pi / 2)):
        p = Pose()
        p.position.x, p.position.y = x, y
        p.orientation.z, p.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
        arr.poses.append(p)
    poses_pub.publish(arr)
    assert spin_until(ex, lambda: got['arena'] and got['robots'])
    tiles = got['arena'][-1].markers[0]
    # tile 0 = (col 0, row 0): the top-left quarter, centre (0.25, 0.75); it vibrates
    assert (tiles.points[0].x, tiles.points[0].y) == (0.25, 0.75)
    assert tiles.colors[0].r == 1.0 and tiles.colors[1].r == pytest.approx(0.85)
    ms = got['robots'][-1].markers
    assert ms[0].action == 3                             # DELETEALL first
    discs = {m.id: m for m in ms if m.ns == 'robots' and m.action == 0}
    assert (discs[2].pose.position.x, discs[2].pose.position.y) == (0.6, 0.2)
    # robot 2 believes p = 0 (sure most tiles vibrate): the red end of the scale
    assert (round(discs[2].color.r * 255), round(discs[2].color.g * 255)) == (214, 39)
    labels = {m.id: m.text for m in ms if m.ns == 'labels'}
    assert labels == {1: '1 ?', 2: '2 V'}
    doc = json.loads(urllib.request.urlopen(node.server.url + 'state.json', timeout=10).read())
    assert doc['poses_t'] == 4.0 and doc['decided'] == 1
    assert [r['id'] for r in doc['robots']] == [1, 2]
    assert doc['robots'][1]['yaw'] == pytest.approx(math.pi / 2)


def test_bad_poses_topic_is_named():
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        with pytest.raises(ValueError, match="poses_topic='/poses' is not allowed"):
            Dashboard(context=ctx, parameter_overrides=[
                Parameter('poses_topic', value='/poses'), Parameter('http_port', value=-1)])
    finally:
        rclpy.try_shutdown(context=ctx)
