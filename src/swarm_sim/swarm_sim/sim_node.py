"""sim_node: the simulated arena (swarm_sim.core.live.LiveSim under a thin ROS shell).

Steps the World of one trial at a fixed physics step ``dt`` and publishes /clock, so every node
runs on sim time. Free-running, it keeps ``rtf`` (real-time factor) when the machine allows and
reports the factor it achieves. In lock-step (docs/live-trial.md, "Lock-step") a step at t is:
the step's ToF (and poses, camera frame), the sample windows asked for in the last step, /clock
t, then StepSync t with every robot's opinion count; the robots step and answer with a StepAck
(their command, opinions and windows so far); once every robot has answered, and every window
they asked for has come in, the bodies are driven to t + dt. A step waits for every robot
however long it takes (a warning names the late robots every ``lockstep_timeout_s``), unless
``lockstep_skip_late`` lets it go on with their last command; a late robot whose node has
left the graph (no publisher on its cmd_vel; DDS notices a killed process within its lease,
up to ~20 s) is dropped: it holds still, is not waited for again, and the monitor reports it
lost while the others go on. The robots' control_period_s must be this node's dt. Before the
first step it waits until every robot and listener is matched on its topics (up to
``wait_for_robots_s``, see there).

Commands: a non-finite cmd_vel (or StepAck command) is rejected; one beyond the robots' limits
(the bounds of speed_mps and turn_rate_rad_s, swarm_robot.core.params) is clamped to them;
both are counted (``malformed`` in the last log line, by reason). The sim refuses to start
(exit 2, one line) when /clock already has a publisher on its domain (looked for during
``CLOCK_CHECK_S`` before it publishes, and until its first step): another trial, or a stray
process, would drive this trial's robots.

Sensing: a robot that starts a sampling pause asks for its window (SampleRequest); the sim
makes it at the robot's pose after the next physics step with the World's sensor model and the
robot's own sensor stream (``LiveSim.window``: the batch engine's draws) and publishes it.

Publications:
    /clock (rosgraph_msgs/Clock, best-effort, depth 1 as rclcpp's ClockQoS): sim time, one
        message per step.
    /arena (swarm_msgs/Arena, transient-local): the tile map, f*, seed; latched.
    /robot_<i>/sample (swarm_msgs/SampleWindow, reliable): the window a robot asked for.
    /sim/step (swarm_msgs/StepSync, reliable): lock-step only, one per step.
    /robot_<i>/tof/center, tof/left, tof/right (sensor_msgs/Range, sensor QoS; reliable in
        lock-step): ToF at 0, +25, -25 deg, m; max_range 1 m (a reading beyond it means
        nothing seen); every tof_period_s.
    /robot_<i>/pose_gt (geometry_msgs/PoseStamped) and /sim/poses (geometry_msgs/PoseArray,
        ordered by robot): ground truth, arena frame 'arena' (m, yaw about z), every
        pose_period_s.
    /camera/image_raw (sensor_msgs/Image, mono8) and /camera/camera_info
        (sensor_msgs/CameraInfo), only with camera:=true; QoS swarm_tracker.qos.IMAGE_OUT
        (reliable, depth 1: it serves camera_node's best-effort subscription, but a 2 MB frame
        arrives reliably only to a reliable one, so run_trial.sh --camera sets camera_node's
        qos_overrides./camera/image_raw.subscription.reliability:=reliable): the overhead
        camera's frame of the arena, its corner markers and the robots with their markers
        (swarm_tracker.core.render.SyntheticCamera, pooled sensor noise), rendered after the
        step at sim time t from the poses of that step and stamped t, every camera_period_s;
        frame_id camera_frame_id. The CameraInfo (same stamp) carries the exact intrinsics
        (plumb_bob, no distortion): camera_node takes it with
        camera_info_topic:=/camera/camera_info. With camera_period_s a multiple of
        pose_period_s, every frame stamp is also a pose_gt stamp.
Subscriptions:
    /robot_<i>/cmd_vel (geometry_msgs/Twist, best-effort, depth 1): linear.x m/s, angular.z
        rad/s; held until the next one (free-running).
    /robot_<i>/sample_request (swarm_msgs/SampleRequest, reliable).
    /lockstep/ack (swarm_msgs/StepAck, reliable): lock-step only; carries the command.
Parameters (read-only):
    n_robots (int, 1..250, default 5); seed (int, default 0): trial 0 of this seed, as the batch
        engine's; fill (double, [0, 1], default 0.48); world_file (string, default ''): a
        world.txt pattern instead of a random one; sensor (string, 'ideal' | 'gamma' |
        'accelerometer', default 'ideal'): the sensor model of the windows
        (swarm_sim.core.sensors); window_s (double, default 0.5) and rate_hz (double,
        default 350.0): the robots' own parameters of these names (the trial's one parameter
        file gives both), the length and rate of the windows made; dt (double, default 0.05):
        physics step, s; fill_after
        (double, [-1, 1], default -1 = fixed) and t_change_s (double, default 600): the
        surface changes at t_change_s (docs/studies.md; /arena is published again); rtf (double,
        default 20.0): target real-time factor; lockstep (bool, default false); tof_period_s
        (double, default 0.05; every step in lock-step); pose_period_s (double, default 0.1);
        wait_for_robots_s (double, default 20.0): wall s to wait, before the first step, until
        every robot's cmd_vel, sample request and ToF topics have matched this node's
        subscription / publishers, every
        /robot_<i>/state has 1 + extra_subscribers subscribers, /swarm/broadcast n_robots +
        extra_subscribers, and /clock has matched n_robots + 1 + extra_subscribers readers
        (robots, monitor, the others); extra_subscribers (int, default 0):
        listeners besides the robots and the monitor (1 when a recorder runs);
        lockstep_timeout_s (double, default 2.0): lock-step: wall s after which a warning names
        the robots a step still waits for (repeated every as long); lockstep_skip_late (bool,
        default false): lock-step: after lockstep_timeout_s go on without the late robots (with
        their last command; counted as late steps; the trial is then no longer exact); t_stop
        (double, default 0 = never): stop stepping at this sim time.
    camera (bool, default false): render and publish the overhead camera. The camera
        parameters below are declared only with camera:=true (swarm_tracker is imported only
        then, so a sim without a camera pays nothing for it); their defaults are
        swarm_tracker's RenderSettings():
    camera_period_s (double, (0, 3600], default 0.5): sim s between frames (the first frame
        at the first step); camera_config_file (string, default ''): tracker/arena YAML of the
        markers drawn ('' = swarm_tracker's config/arena.yaml, robots 1..5; more robots need a
        file with a marker each, as camera_node's config_file); camera_width_px,
        camera_height_px (int, default 1920, 1080): frame size; camera_focal_px (double,
        default 1350.0); camera_blur_sigma_px (double, [0, 50], default 0.8): optics;
        camera_noise_sigma (double, [0, 100], default 3.0): sensor noise, grey levels;
        camera_frame_id (string, default 'camera'). The noise comes from the trial's seed
        (child_seed(seed, 0, CAMERA_STREAM)). A 1080p frame costs ~12 ms to render (more on a
        loaded machine) plus ~2 MB to send: keep rtf / camera_period_s to a few frames per wall
        second.
"""

from __future__ import annotations

import array
import math
import os
import sys
import time

from geometry_msgs.msg import Pose, PoseArray, PoseStamped, Twist
import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import CameraInfo, Image, Range

from swarm_msgs.msg import Arena, SampleRequest, SampleWindow, StepAck, StepSync
from swarm_robot import qos
from swarm_robot.core import rng
from swarm_robot.core.guard import Rejections
from swarm_robot.core.params import param_specs, SensingParams
from swarm_robot.node_utils import declare, RejectLog, run_node, spin, to_time, UNKNOWN_NODE
from swarm_sim.core.live import LiveSim
from swarm_sim.core.world import WorldConfig
from swarm_sim.node_params import camera_specs, SIM_NODE_SPECS

TOF_NAMES = ('center', 'left', 'right')
TOF_FOV_RAD = math.radians(27.0)
# seed stream of the camera's sensor noise (swarm_robot.core.rng's layout)
CAMERA_STREAM = rng.CAMERA
# a robot's command limits: the largest speed and turn rate its parameters allow
MAX_V_MPS = float(param_specs()['speed_mps'].hi)
MAX_OMEGA_RAD_S = float(param_specs()['turn_rate_rad_s'].hi)
CLOCK_CHECK_S = 2.0   # wall s the sim looks for another /clock publisher before it starts


class SimNode(Node):

    def __init__(self, **kwargs):
        # the sim is the source of /clock: it never runs on sim time itself, whatever the
        # shared parameter file says
        kwargs['parameter_overrides'] = [p for p in kwargs.get('parameter_overrides', [])
                                         if p.name != 'use_sim_time']
        kwargs['parameter_overrides'].append(Parameter('use_sim_time', value=False))
        super().__init__('sim_node', **kwargs)
        v = declare(self, SIM_NODE_SPECS)
        g = v.__getitem__
        if g('world_file') is not None and not os.path.isfile(g('world_file')):
            raise ValueError(f"world_file={g('world_file')!r} is not allowed: no such file")
        self.n = int(g('n_robots'))
        fill_after = float(g('fill_after'))
        cfg = WorldConfig(n_robots=self.n, fill=float(g('fill')), sensor=g('sensor'),
                          pattern_file=g('world_file'), dt=float(g('dt')),
                          fill_after=None if fill_after < 0 else fill_after,
                          t_change_s=float(g('t_change_s')))
        sensing = SensingParams(window_s=float(g('window_s')), rate_hz=float(g('rate_hz')))
        self.sim = LiveSim(cfg, accel_model=None, tof_period_s=g('tof_period_s'),
                           pose_period_s=g('pose_period_s'), sensing=sensing)
        self.seed = int(g('seed'))
        self.sim.reset(self.seed)
        self.dt = cfg.dt
        self.rtf = float(g('rtf'))
        self.lockstep = bool(g('lockstep'))
        self.wait_for_robots_s = float(g('wait_for_robots_s'))
        self.extra_subscribers = int(g('extra_subscribers'))
        self.lockstep_timeout_s = float(g('lockstep_timeout_s'))
        self.lockstep_skip_late = bool(g('lockstep_skip_late'))
        self.t_stop = float(g('t_stop'))
        self.camera = None
        self.camera_render_s = 0.0
        if g('camera'):
            self._setup_camera()

        self.cmd = np.zeros((self.n, 2))
        self.answered = np.zeros(self.n, dtype=bool)  # lock-step: acked the current step
        self.dropped = np.zeros(self.n, dtype=bool)   # lock-step: robots gone, not waited for
        self.sent = np.zeros(self.n, dtype=np.int64)   # opinions each robot broadcast so far
        self.wanted = np.zeros(self.n, dtype=np.int64)   # windows each robot asked for (acks)
        self.asked = np.zeros(self.n, dtype=np.int64)    # highest window request received
        self._requests: list = []                        # (robot index, seq) to serve
        self.rejections = Rejections()
        self.refusal: str | None = None   # why the sim stops before its first step
        self._reject_log = RejectLog(self)
        self.late_steps = 0
        self.steps = 0
        self.windows = 0
        self._warned_wall = 0.0

        self._refuse_other_clock()
        self.clock_pub = self.create_publisher(ClockMsg, '/clock', qos.CLOCK)
        self.arena_pub = self.create_publisher(Arena, '/arena', qos.LATCHED)
        self.poses_pub = self.create_publisher(PoseArray, '/sim/poses', 10)
        self.sample_pub, self.tof_pub, self.pose_pub, self.cmd_sub = [], [], [], []
        self.request_sub = []
        for i in range(1, self.n + 1):
            ns = f'/robot_{i}'
            self.sample_pub.append(self.create_publisher(SampleWindow, f'{ns}/sample',
                                                         qos.STATE))
            self.request_sub.append(self.create_subscription(
                SampleRequest, f'{ns}/sample_request',
                lambda m, k=i - 1: self._on_request(k, m), qos.STATE))
            q_tof = qos.LOCKSTEP_SENSOR if self.lockstep else qos.SENSOR
            self.tof_pub.append([self.create_publisher(Range, f'{ns}/tof/{name}', q_tof)
                                 for name in TOF_NAMES])
            self.pose_pub.append(self.create_publisher(PoseStamped, f'{ns}/pose_gt', 10))
            self.cmd_sub.append(self.create_subscription(
                Twist, f'{ns}/cmd_vel', lambda m, k=i - 1: self._on_cmd(k, m), qos.COMMAND))
        if self.lockstep:
            self.step_pub = self.create_publisher(StepSync, '/sim/step', qos.STATE)
            self.ack_sub = self.create_subscription(StepAck, '/lockstep/ack', self._on_ack,
                                                    qos.STATE)
        self._publish_arena()
        self._ranges = self._make_ranges()
        self._wall_start = None
        self._created = time.monotonic()
        self._step_wall = time.monotonic()
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        period = 0.001 if self.lockstep else max(0.001, self.dt / self.rtf)
        self.timer = self.create_timer(period, self._tick, clock=self._wall)
        self.get_logger().info(
            f'{self.n} robots, seed {self.seed}, f={self.sim.world.pattern.mean():.2f}, '
            f'dt={self.dt} s, ' + ('lock-step' if self.lockstep else f'rtf {self.rtf}'))

    @property
    def malformed(self) -> int:
        return self.rejections.total

    def _refuse_other_clock(self):
        """ValueError (exit 2) if another node publishes /clock on this domain."""
        end = time.monotonic() + CLOCK_CHECK_S
        while True:
            pubs = self.get_publishers_info_by_topic('/clock')
            # the graph may list an endpoint before its node's name: wait a moment for it
            if pubs and time.monotonic() < end and any(
                    e.node_name == UNKNOWN_NODE for e in pubs):
                time.sleep(0.1)
                continue
            if pubs:
                raise ValueError(self._clock_taken(pubs))
            if time.monotonic() >= end:
                return
            time.sleep(0.1)

    @staticmethod
    def _clock_taken(pubs) -> str:
        who = ', '.join(f"{e.node_namespace.rstrip('/')}/{e.node_name}" for e in pubs)
        return (f"/clock already has a publisher on ROS_DOMAIN_ID="
                f"{os.environ.get('ROS_DOMAIN_ID', '0')} ({who}): another trial or process uses "
                'this domain; give this trial a domain of its own')

    def _command(self, k: int, v: float, om: float, what: str) -> tuple | None:
        """Robot k's command as the sim drives it: None if it is not finite (rejected),
        else clamped to the robots' limits (counted)."""
        if not (math.isfinite(v) and math.isfinite(om)):
            self._reject('cmd_not_finite', f'a non-finite {what} of robot {k + 1}: '
                         f'v={v}, omega={om}')
            return None
        cv = min(max(v, -MAX_V_MPS), MAX_V_MPS)
        co = min(max(om, -MAX_OMEGA_RAD_S), MAX_OMEGA_RAD_S)
        if (cv, co) != (v, om):
            self._reject('cmd_clamped', f'{what} of robot {k + 1} beyond the limits '
                         f'(|v| <= {MAX_V_MPS:g} m/s, |omega| <= {MAX_OMEGA_RAD_S:g} rad/s): '
                         f'v={v:g}, omega={om:g}, clamped')
        return cv, co

    def _reject(self, reason: str, what: str):
        self.rejections.add(reason)
        self._reject_log(reason, what)

    def _setup_camera(self):
        """Declare the camera parameters and build the camera (swarm_tracker, lazily)."""
        from swarm_robot.core.rng import child_seed
        from swarm_tracker import qos as tracker_qos
        from swarm_tracker.core.config import load_config
        from swarm_tracker.core.render import RenderSettings
        from swarm_tracker.core.sim_camera import SimCamera

        g = declare(self, camera_specs()).__getitem__
        settings = RenderSettings(
            width=int(g('camera_width_px')), height=int(g('camera_height_px')),
            focal_px=float(g('camera_focal_px')), blur_sigma_px=float(g('camera_blur_sigma_px')),
            noise_sigma=float(g('camera_noise_sigma')), color=False, noise_mode='pooled')
        noise = np.random.default_rng(child_seed(self.seed, 0, CAMERA_STREAM))
        self.camera = SimCamera(load_config(g('camera_config_file') or None), settings,
                                float(g('camera_period_s')), noise, range(1, self.n + 1),
                                self.sim.world.pattern)
        self._camera_frame_id = g('camera_frame_id')
        info = self.camera.camera_info()
        self._camera_info = CameraInfo(
            width=info.width, height=info.height, distortion_model=info.distortion_model,
            d=list(info.d), k=list(info.k), r=list(info.r), p=list(info.p))
        self._camera_info.header.frame_id = self._camera_frame_id
        self.image_pub = self.create_publisher(Image, '/camera/image_raw', tracker_qos.IMAGE_OUT)
        self.info_pub = self.create_publisher(CameraInfo, '/camera/camera_info',
                                              tracker_qos.IMAGE_OUT)
        self.get_logger().info(
            f'camera: {settings.width}x{settings.height} mono8, focal {settings.focal_px} px, '
            f'every {self.camera.period_s} s of sim time on /camera/image_raw')

    def _publish_frame(self, t: float, stamp):
        """Render the robots at their poses of this step and publish image and camera_info."""
        w0 = time.monotonic()
        f = self.camera.frame(t, self.sim.world.poses)
        msg = Image()
        msg.header.stamp = stamp
        msg.header.frame_id = self._camera_frame_id
        msg.height, msg.width, msg.step = f.height, f.width, f.step
        msg.encoding = f.encoding
        msg.is_bigendian = 0
        # an array.array is taken as is; bytes would be checked value by value (~0.1 s / 2 MB)
        data = array.array('B')
        data.frombytes(f.data)
        msg.data = data
        self.image_pub.publish(msg)
        self._camera_info.header.stamp = stamp
        self.info_pub.publish(self._camera_info)
        self.camera_render_s += time.monotonic() - w0

    def _publish_arena(self):
        w = self.sim.world
        msg = Arena()
        msg.header.frame_id = 'arena'
        msg.size_m = float(w.config.arena.size_m)
        msg.tiles_per_side = int(w.config.arena.tiles_per_side)
        msg.vibrating = [int(v) for v in w.pattern.astype(np.uint8).reshape(-1)]
        msg.fill = float(w.pattern.mean())
        msg.seed = self.seed
        self.arena_pub.publish(msg)

    def _on_cmd(self, k: int, msg: Twist):
        cmd = self._command(k, float(msg.linear.x), float(msg.angular.z), 'cmd_vel')
        if cmd is not None and not self.lockstep:
            self.cmd[k] = cmd

    def _on_request(self, k: int, msg: SampleRequest):
        if msg.robot_id != k + 1 or msg.seq != self.asked[k] + 1:
            return self._reject('request_seq', f'sample request {msg.seq} of robot '
                                f"{msg.robot_id} on robot {k + 1}'s topic (expected "
                                f'{self.asked[k] + 1})')
        self.asked[k] = msg.seq
        self._requests.append((k, int(msg.seq)))
        if self.lockstep:
            self._tick()

    def _on_ack(self, msg: StepAck):
        k = int(msg.robot_id) - 1
        t = msg.stamp.sec + msg.stamp.nanosec * 1e-9
        if not (0 <= k < self.n) or abs(t - self.sim.time) > 0.25 * self.dt:
            return self._reject('ack_step', f'a StepAck of robot {msg.robot_id} for '
                                f't={t:.3f} s (the step is at t={self.sim.time:.3f} s)')
        cmd = self._command(k, float(msg.v), float(msg.omega), 'StepAck command')
        if cmd is None:
            return
        self.cmd[k] = cmd
        self.sent[k] = msg.opinions_sent
        self.wanted[k] = msg.windows_requested
        self.answered[k] = True
        if self._wall_start is not None:
            self._tick()  # steps once every robot has answered

    def _all_answered(self) -> bool:
        live = ~self.dropped
        return bool((self.answered | self.dropped).all()
                    and (self.asked >= self.wanted)[live].all())

    def _drop_gone(self, late: list) -> list:
        """Lock-step: drop the late robots whose node has left the graph (no publisher on
        its cmd_vel any more); they hold still from now on. Returns their ids."""
        gone = [i for i in late if self.cmd_sub[i - 1].get_publisher_count() == 0]
        for i in gone:
            self.dropped[i - 1] = True
            self.cmd[i - 1] = 0.0
            self.get_logger().error(
                f'lock-step: robot {i} is gone (its node left the graph): dropped after '
                f'{self.lockstep_timeout_s} s at t={self.sim.time:.2f} s; the trial goes on '
                'without it')
        return gone

    def _robots_ready(self) -> bool:
        """Every robot is up, and every listener that must not miss its first messages (the
        monitor on each state, ``extra_subscribers`` more such as a recorder) has subscribed;
        the robots, the monitor and the extra listeners to /clock too (all run on sim time)."""
        extra = self.extra_subscribers
        # this node's own topics by their DDS matches (a best-effort message sent before its
        # reader matched is lost, and the graph shows a reader before it matches), the others
        # by the graph
        lock = (not self.lockstep
                or (self.ack_sub.get_publisher_count() >= self.n
                    and self.step_pub.get_subscription_count() >= self.n))
        return (lock and all(self.cmd_sub[k].get_publisher_count() > 0
                             and self.request_sub[k].get_publisher_count() > 0
                             and self.sample_pub[k].get_subscription_count() > 0
                             and all(p.get_subscription_count() > 0 for p in self.tof_pub[k])
                             and self.count_subscribers(f'/robot_{k + 1}/state') >= 1 + extra
                             for k in range(self.n))
                and self.count_subscribers('/swarm/broadcast') >= self.n + extra
                and self.clock_pub.get_subscription_count() >= self.n + 1 + extra)

    def _tick(self):
        try:
            self._advance()
        except Exception:
            # a SIGINT/SIGTERM shuts the context down under a running step (its publishers
            # then fail): a normal stop, not an error to log
            if self.context.ok():
                raise

    def _advance(self):
        now = time.monotonic()
        if self.refusal is not None:
            return
        if self._wall_start is None:
            if self.count_publishers('/clock') > 1:   # another appeared while waiting
                pubs = self.get_publishers_info_by_topic('/clock')
                if (any(e.node_name == UNKNOWN_NODE for e in pubs)
                        and now - self._created < self.wait_for_robots_s):
                    return                             # its name comes a moment later
                self.refusal = self._clock_taken(pubs)
                return
            ready = self._robots_ready()
            if not ready and now - self._created < self.wait_for_robots_s:
                return
            if ready:
                self.get_logger().info(f'clock started: all {self.n} robots and listeners ready')
            else:
                self.get_logger().warning(
                    f'clock started after waiting {self.wait_for_robots_s} s, without every '
                    'robot or listener ready')
            self._wall_start = now
            self._step_wall = now
            self._publish_step(self.sim.time, tof=True, poses=True)
            return
        if self._at_stop():
            return
        if self.lockstep:
            if self._all_answered():
                self._do_step()
            elif now - self._step_wall > self.lockstep_timeout_s * (1 + self._warned_wall):
                self._warned_wall += 1
                late = (np.flatnonzero((~self.answered | (self.asked < self.wanted))
                                       & ~self.dropped) + 1).tolist()
                if self._drop_gone(late) and self._all_answered():
                    self._do_step()
                elif self.lockstep_skip_late:
                    self.late_steps += 1
                    self.get_logger().warning(
                        f'lock-step: no answer from robot(s) {late} for the step at '
                        f't={self.sim.time:.2f} s after {self.lockstep_timeout_s} s: stepping '
                        f'on with their last command ({self.late_steps} such steps)')
                    self._do_step()
                else:
                    self.get_logger().warning(
                        f'lock-step: the step at t={self.sim.time:.2f} s has waited '
                        f'{now - self._step_wall:.1f} s for robot(s) {late}')
            return
        due = int((now - self._wall_start) * self.rtf / self.dt) - self.steps
        for _ in range(min(due, 10)):
            if self._at_stop():
                break
            self._do_step()

    def _at_stop(self) -> bool:
        """Sim time has reached ``t_stop`` (when one is set)."""
        return bool(self.t_stop) and self.sim.time >= self.t_stop

    def _publish_clock(self):
        self.clock_pub.publish(ClockMsg(clock=to_time(self.sim.time)))

    def _do_step(self):
        w = self.sim.world
        before = w.pattern
        out = self.sim.step(self.cmd)
        if w.pattern is not before:       # the surface changed (fill_after): tell the viewers
            self._publish_arena()
        self.steps += 1
        self._publish_step(out.time, out.tof_due or self.lockstep, out.poses_due)

    def _publish_step(self, t: float, tof: bool, poses: bool):
        """The data of the step at ``t``, its clock last (and in lock-step its StepSync): a
        robot that wakes for the step finds its ToF and windows already queued."""
        self.answered[:] = False
        self._warned_wall = 0.0
        self._step_wall = time.monotonic()
        stamp = to_time(t)
        self._serve_requests(stamp)
        if tof:
            self._publish_tof(stamp)
        if poses:
            self._publish_poses(stamp)
        if self.camera is not None and self.camera.due(t):
            self._publish_frame(t, stamp)
        self._publish_clock()
        if self.lockstep:
            sync = StepSync()
            sync.stamp = stamp
            sync.opinions_sent = [int(x) for x in self.sent]
            self.step_pub.publish(sync)

    def _serve_requests(self, stamp):
        """The windows asked for, made at the robots' poses now."""
        requests, self._requests = self._requests, []
        rate = float(self.sim.sensing.rate_hz)
        for k, seq in requests:
            w = self.sim.window(k)
            msg = SampleWindow()
            msg.header.stamp = stamp
            msg.header.frame_id = f'robot_{k + 1}/imu'
            msg.robot_id = k + 1
            msg.seq = seq
            msg.sample_rate_hz = rate
            msg.ax = w.ax[0]
            msg.ay = w.ay[0]
            msg.az = w.az[0]
            msg.energy = float(w.energy[0])
            self.sample_pub[k].publish(msg)
            self.windows += 1

    def _publish_tof(self, stamp):
        # the step's own observation: its ToF was computed with the poses (one cast a step)
        tof = self.sim.last_obs.tof_mm / 1000.0
        for i in range(self.n):
            for j in range(3):
                r = self._ranges[i][j]
                r.header.stamp = stamp
                r.range = float(tof[i, j]) if math.isfinite(tof[i, j]) else math.inf
                self.tof_pub[i][j].publish(r)

    def _make_ranges(self):
        """One Range message per sensor, filled once; a step only sets stamp and range."""
        out = []
        for i in range(self.n):
            row = []
            for name in TOF_NAMES:
                r = Range()
                r.header.frame_id = f'robot_{i + 1}/tof_{name}'
                r.radiation_type = Range.INFRARED
                r.field_of_view = TOF_FOV_RAD
                r.min_range = 0.0
                r.max_range = 1.0
                row.append(r)
            out.append(row)
        return out

    def _publish_poses(self, stamp):
        poses = self.sim.world.poses
        arr = PoseArray()
        arr.header.stamp = stamp
        arr.header.frame_id = 'arena'
        for i in range(self.n):
            p = Pose()
            p.position.x, p.position.y = float(poses[i, 0]), float(poses[i, 1])
            p.orientation.z = math.sin(poses[i, 2] / 2)
            p.orientation.w = math.cos(poses[i, 2] / 2)
            arr.poses.append(p)
            ps = PoseStamped()
            ps.header = arr.header
            ps.pose = p
            self.pose_pub[i].publish(ps)
        self.poses_pub.publish(arr)

    def achieved_rtf(self) -> float:
        if self._wall_start is None:
            return 0.0
        # up to the last step: a sim held at t_stop is not slower for waiting to be stopped
        return self.sim.time / max(1e-9, self._step_wall - self._wall_start)


def _report(node: SimNode):
    if node.refusal is not None:
        return
    node.get_logger().info(
        f'stopped at t={node.sim.time:.2f} s after {node.steps} steps, achieved rtf '
        f'{node.achieved_rtf():.1f}, late lock-step steps {node.late_steps}, '
        f'windows {node.windows}, malformed inputs {node.malformed}'
        + ''.join(f', {r} {n}' for r, n in node.rejections.items())
        + (f', camera frames {node.camera.frames} '
           f'({1e3 * node.camera_render_s / max(1, node.camera.frames):.1f} ms wall each to '
           'render and publish)' if node.camera is not None else ''))


def main(args=None):
    # publish() sends at once, as scripts/env.sh sets for every node: Fast DDS's asynchronous
    # default queued samples that a busy sending thread then dropped for every reader
    # (docs/bags.md). Set before rclpy.init; an explicit RMW_FASTRTPS_PUBLICATION_MODE wins.
    os.environ.setdefault('RMW_FASTRTPS_PUBLICATION_MODE', 'SYNCHRONOUS')
    return run_node('sim_node', SimNode, args, loop=_run, on_exit=_report)


def _run(node: SimNode) -> int:
    """Spin until stopped; exit 2 with one line if the sim refused to start its clock."""
    spin(node, until=lambda: node.refusal is not None)
    if node.refusal is not None:
        print(f'sim_node: {node.refusal}', file=sys.stderr)
        return 2
    return 0


if __name__ == '__main__':
    sys.exit(main())
