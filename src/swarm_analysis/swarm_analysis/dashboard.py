"""dashboard: a live view of a trial in the browser, and its markers for RViz / Foxglove.

Feeds every message it watches into a ``swarm_analysis.core.dashboard.TrialView`` and, with
``http_port`` >= 0, serves the page that draws it (``swarm_analysis.core.dashboard_server``,
aiohttp in a thread of its own: the rclpy executor is the project's ``spin``). Open
http://127.0.0.1:8080/ (the default): the arena's tiles, each robot's pose, heading, belief
(colour) and decision, the broadcasts, a timeline of beliefs and decisions, the trial clock
and the achieved real-time factor. Whatever the port, it publishes the same picture as markers,
so a bag of the trial holds it too. A malformed message is logged (throttled), counted and
otherwise ignored.

Subscriptions:
    /arena (swarm_msgs/Arena, transient-local): the tiles.
    <poses_topic> (geometry_msgs/PoseArray, reliable): robot i + 1 at index i; x, y in m, yaw
        from the quaternion; NaN = no pose.
    /robot_<i>/state (swarm_msgs/RobotState, reliable), i = 1..n_robots: belief, decision.
    /swarm/broadcast (swarm_msgs/Opinion, best-effort): the messages as they are sent.
    /trial/result (swarm_msgs/TrialResult, transient-local): the end of the trial.
    /clock (through use_sim_time): the trial clock, only forward and in steps the sim can
        make (swarm_robot.core.guard.ClockGuard).
Publications:
    /viz/arena (visualization_msgs/MarkerArray, transient-local): the tiles (a CUBE_LIST,
        vibrating ones orange) and the border, frame ``frame_id``; again whenever /arena does.
    /viz/robots (visualization_msgs/MarkerArray, reliable): every ``viz_period_s`` of sim time
        (on the poses that arrive): per robot a disc in its belief colour (red p = 0 .. blue
        p = 1), a heading arrow and a label "<id> ?|V|N" (decision); DELETEALL first.
Parameters (read-only):
    n_robots (int, 1..100, default 5): robots 1..n_robots.
    http_port (int, -1..65535, default 8080): the page's port; 0 = any free port (the log
        says which), -1 = no page (markers only).
    host (string, default '127.0.0.1'): the address the page is served on.
    poses_topic (string, default '/sim/poses'): '/sim/poses' (sim ground truth) or
        '/tracker/poses' (overhead tracker).
    viz_period_s (double, (0, 3600], default 1.0): sim s between /viz/robots (the robots'
        state_period_s).
    frame_id (string, default 'arena'): frame of the markers.
    page_period_s (double, [0.02, 10], default 0.1): wall s between the page's updates.
"""

from __future__ import annotations

import math
import sys
import time

from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Point, PoseArray
from rcl_interfaces.msg import ParameterType
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from swarm_analysis.core import dashboard as dash
from swarm_analysis.core.dashboard_server import DashboardServer
from swarm_msgs.msg import Arena, Opinion, RobotState, TrialResult
from swarm_robot import qos
from swarm_robot.core.guard import ClockGuard
from swarm_robot.node_utils import guard_clock, plain, run_node, spin


class Dashboard(Node):

    def __init__(self, **kwargs):
        kwargs.setdefault('parameter_overrides', [])
        if not any(p.name == 'use_sim_time' for p in kwargs['parameter_overrides']):
            kwargs['parameter_overrides'].append(Parameter('use_sim_time', value=True))
        super().__init__('dashboard', **kwargs)
        if self.get_parameter('use_sim_time').value:
            # the trial's clock only forward, in steps its sim can make (core.guard)
            guard_clock(self, ClockGuard(), lambda reason, t: self.get_logger().warning(
                f'rejected ({reason}): /clock t={t:.3f} s', throttle_duration_sec=5.0))
        P = ParameterType
        for name, default, desc, ptype, lo, hi in (
                ('n_robots', 5, 'robots 1..n_robots', P.PARAMETER_INTEGER, 1, 100),
                ('http_port', 8080, "the page's port (0 any, -1 no page)", P.PARAMETER_INTEGER,
                 -1, 65535),
                ('host', '127.0.0.1', 'address the page is served on', P.PARAMETER_STRING,
                 None, None),
                ('poses_topic', '/sim/poses', '/sim/poses or /tracker/poses',
                 P.PARAMETER_STRING, None, None),
                ('viz_period_s', 1.0, 'sim s between /viz/robots', P.PARAMETER_DOUBLE,
                 1e-3, 3600.0),
                ('frame_id', 'arena', 'frame of the markers', P.PARAMETER_STRING, None, None),
                ('page_period_s', 0.1, "wall s between the page's updates",
                 P.PARAMETER_DOUBLE, 0.02, 10.0)):
            self.declare_parameter(name, default, plain(name, ptype, desc, lo, hi))
        g = lambda name: self.get_parameter(name).value  # noqa: E731
        self.poses_topic = g('poses_topic')
        if self.poses_topic not in dash.POSE_TOPICS:
            raise ValueError(f'poses_topic={self.poses_topic!r} is not allowed: use '
                             + ' or '.join(dash.POSE_TOPICS))
        self.viz_period_s = float(g('viz_period_s'))
        self.frame_id = g('frame_id')
        self.view = dash.TrialView('live')
        self.malformed = 0
        self._last_viz = -math.inf

        self.arena_pub = self.create_publisher(MarkerArray, '/viz/arena', qos.LATCHED)
        self.robots_pub = self.create_publisher(MarkerArray, '/viz/robots', qos.STATE)
        self.create_subscription(Arena, '/arena', lambda m: self._on('/arena', m), qos.LATCHED)
        self.create_subscription(PoseArray, self.poses_topic, self._on_poses, qos.STATE)
        for i in range(1, int(g('n_robots')) + 1):
            topic = f'/robot_{i}/state'
            self.create_subscription(RobotState, topic, lambda m, t=topic: self._on(t, m),
                                     qos.STATE)
        self.create_subscription(Opinion, '/swarm/broadcast',
                                 lambda m: self._on('/swarm/broadcast', m), qos.BROADCAST)
        self.create_subscription(TrialResult, '/trial/result',
                                 lambda m: self._on('/trial/result', m), qos.LATCHED)
        self.create_timer(0.1, self._tick, clock=Clock(clock_type=ClockType.STEADY_TIME))

        self.server = None
        port = int(g('http_port'))
        if port >= 0:
            self.server = DashboardServer(self.view, g('host'), port,
                                          period_s=float(g('page_period_s')))
            try:
                url = self.server.start()
            except OSError as exc:
                raise ValueError(f'http_port={port}: {exc}') from exc
            self.get_logger().info(f'serving the dashboard on {url}')

    def sim_now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _tick(self):
        self.view.set_clock(self.sim_now(), time.monotonic())

    def _on(self, topic: str, msg):
        try:
            ev = dash.to_event(topic, msg)
        except ValueError as exc:
            self.malformed += 1
            self.get_logger().warning(f'malformed message ignored ({self.malformed} so far): '
                                      f'{exc}', throttle_duration_sec=5.0)
            return None
        self.view.apply(ev)
        if ev['kind'] == 'arena':
            self.arena_pub.publish(self._markers(dash.arena_markers(ev, self.frame_id)))
        return ev

    def _on_poses(self, msg: PoseArray):
        ev = self._on(self.poses_topic, msg)
        if ev is None or ev['t'] < self._last_viz + self.viz_period_s - 1e-9:
            return
        self._last_viz = ev['t']
        markers = dash.robot_markers(self.view.robots(), self.frame_id)
        self.robots_pub.publish(self._markers(markers, msg.header.stamp))

    @staticmethod
    def _markers(descs: list, stamp=None) -> MarkerArray:
        out = MarkerArray()
        for d in descs:
            m = Marker()
            m.header.frame_id = d['frame_id']
            if stamp is not None:
                m.header.stamp = stamp
            m.ns, m.id, m.type = d['ns'], int(d['id']), int(d['type'])
            m.action = int(d.get('action', dash.ADD))
            if 'pose' in d:
                x, y, z, yaw = d['pose']
                m.pose.position.x, m.pose.position.y, m.pose.position.z = x, y, z
                m.pose.orientation.z = math.sin(yaw / 2)
                m.pose.orientation.w = math.cos(yaw / 2)
            else:
                m.pose.orientation.w = 1.0
            if 'scale' in d:
                m.scale.x, m.scale.y, m.scale.z = (float(v) for v in d['scale'])
            if 'rgba' in d:
                m.color = ColorRGBA(r=d['rgba'][0], g=d['rgba'][1], b=d['rgba'][2],
                                    a=d['rgba'][3])
            m.points = [Point(x=float(p[0]), y=float(p[1]), z=float(p[2]))
                        for p in d.get('points', ())]
            m.colors = [ColorRGBA(r=c[0], g=c[1], b=c[2], a=c[3]) for c in d.get('colors', ())]
            m.text = d.get('text', '')
            m.lifetime = Duration(sec=0, nanosec=0)
            m.frame_locked = False
            out.markers.append(m)
        return out


def _on_exit(node: Dashboard):
    if node.server is not None:
        node.server.stop()


def main(args=None):
    return run_node('dashboard', Dashboard, args, loop=spin, on_exit=_on_exit)


if __name__ == '__main__':
    sys.exit(main())
