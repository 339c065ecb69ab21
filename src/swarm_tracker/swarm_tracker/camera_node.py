"""camera_node: overhead ArUco tracking of the swarm (thin node over swarm_tracker.core).

Frames come from an image topic, a V4L2 device or a video file; each is handed to
``swarm_tracker.core.pipeline.ArenaTracker`` and the poses are published. Device and file reads
block, so they run in a reader thread that keeps only the newest frame; a timer polls it without
blocking. Image-topic frames are processed in the subscription callback.

Subscriptions:
    <image_topic> (sensor_msgs/Image, only when source = 'topic'; QoS qos.IMAGE: best effort,
        depth 1; history, depth and reliability may be overridden with ROS 2's QoS override
        parameters, e.g. qos_overrides./camera/image_raw.subscription.reliability:=reliable,
        which frames above ~0.5 MB need with Fast DDS: see qos.py). Encodings: mono8, bgr8,
        rgb8, bgra8, rgba8, 8UC1/3/4, mono16, 16UC1, yuv422 (UYVY), yuv422_yuy2 (YUYV). The
        header stamp is the frame time.
    <camera_info_topic> (sensor_msgs/CameraInfo, only when camera_info_topic is set and no
        calibration_file is given; QoS qos.IMAGE): the camera's intrinsics and distortion
        (plumb_bob or rational_polynomial; an all-zero K = uncalibrated, then focal_px or the
        config file's camera.focal_px apply). Frames are skipped until the first one arrives;
        a changed one replaces the calibration (the homography is refitted).

Frame times (the stamps of everything published for a frame): image topic, the image's header
stamp (the node clock if it is zero); video file, ``file_start_time_s`` + the frame's time in
the file (its container timestamp, CAP_PROP_POS_MSEC; index / frame rate where the container
gives none, counted in diagnostics ``stamp_fallbacks``); device, the node clock when the frame
was grabbed (before decoding).

At start (and on an all-zero camera_info K) a warning says when the camera runs without
intrinsics, or with only focal_px, and the position error that costs (measured on the test
renderer: core.calibration.ERROR_NO_INTRINSICS_MM, ERROR_FOCAL_ONLY_MM).

Publications (QoS qos.POSES: reliable, depth 10, unless noted):
    /tracker/poses (geometry_msgs/PoseArray): after every frame, one pose per configured robot
        in ascending robot number (the order of ``robot_markers.ids``); position x, y in arena
        metres (z = 0), orientation = yaw about +z; stamp = the frame time. Only poses
        measured in this frame: a robot not measured in it (missed, not yet confirmed, or
        gone) has NaN position and orientation; an older pose is never republished here.
        frame_id = ``frame_id``.
    /tracker/tracks (swarm_msgs/TrackedPoses): after every frame, every confirmed track younger
        than ``max_age_s``, each with its own capture stamp, age_s and stale flag (true: not
        measured in this frame, the last measured pose); with stale_poses 'omit' only those
        measured in this frame. Same header as /tracker/poses.
    /robot_<i>/pose_tracked (geometry_msgs/PoseStamped): robot number i, whenever its marker
        was measured and accepted in a frame; stamp = the frame time.
    /tracker/diagnostics (diagnostic_msgs/DiagnosticArray, QoS qos.DIAGNOSTICS): every
        ``diagnostics_period_s``: one status 'swarm_tracker: camera_node' with frame_rate_hz,
        detection_rate (robot markers found / configured, last 5 s), rejected_jumps (total),
        frames, unknown_ids (total), homography (ok / missing), homography_rms_px,
        heights_corrected, camera_info (unused / waiting / received), frames_skipped (frames
        dropped while waiting for camera_info), and per robot age_s; level STALE without
        frames for 2 s, ERROR without a homography, WARN below 50 % detection, else OK;
        for device and file sources also read_failures and stamp_fallbacks.

Parameters (read-only unless noted):
    source (string, 'topic'): 'topic' | 'device' | 'file'.
    image_topic (string, '/camera/image_raw'): for source 'topic'.
    device (string, '0'): V4L2 index ('0') or path ('/dev/video0'), for source 'device'.
    capture_width, capture_height (int, 0 px): requested device frame size, 0 = the default.
    video_file (string, ''): for source 'file'.
    file_fps (double, 0.0 Hz, [0, 1000]): pace of a video file, 0 = its own frame rate.
    loop_file (bool, false): restart the file at its end.
    file_start_time_s (double, 0.0 s, [0, 1e10]): the stamp of a video file's time 0.
    stale_poses (string, 'flag'): 'flag' | 'omit': robots not measured in a frame are on
        /tracker/tracks with stale = true, or left out.
    config_file (string, ''): tracker/arena YAML; '' = the packaged config/arena.yaml.
    calibration_file (string, ''): camera calibration (ROS camera_calibration YAML or OpenCV
        FileStorage); enables undistortion and the marker-height correction.
    focal_px (double, 0.0 px, [0, 1e6]): without a calibration file, the focal length of an
        ideal camera (principal point at the image centre, no distortion), which enables the
        marker-height correction; 0 = the config file's camera.focal_px. The synthetic camera's
        is RenderSettings.focal_px (1350 by default).
    camera_info_topic (string, ''): take the calibration from this CameraInfo topic (e.g.
        '/camera/camera_info', which sim_node publishes with camera:=true); '' = none.
    frame_id (string, 'arena'): frame of the published poses.
    poll_rate_hz (double, 100.0 Hz, [1, 1000]): how often the reader thread's frame is polled.
    diagnostics_period_s (double, 1.0 s, [0.1, 60]).
    max_speed_mps (double, m/s, (0, 100]), jump_tolerance_m (double, m, [0, 10]),
    max_age_s (double, s, (0, 1e6]), reacquire_frames (int, [1, 100000]), confirm_frames
        (int, [1, 100000]; consistent reads before a new track is published): tracking
        continuity; defaults from the config file; changeable at run time (validated).
"""

from __future__ import annotations

from dataclasses import replace
import math
import sys
import threading
import time

import cv2
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Pose, PoseArray, PoseStamped
import numpy as np
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos_overriding_options import QoSOverridingOptions
from rclpy.time import Time
from sensor_msgs.msg import CameraInfo, Image

from swarm_msgs.msg import TrackedPose, TrackedPoses
from swarm_tracker import qos
from swarm_tracker.core.calibration import (
    calibration_from_camera_info,
    intrinsics_warning,
    load_calibration,
)
from swarm_tracker.core.config import CameraParams, load_config, TrackingParams
from swarm_tracker.core.image import image_to_gray
from swarm_tracker.core.pipeline import ArenaTracker, FrameResult
from swarm_tracker.core.pose import yaw_to_quaternion
from swarm_tracker.core.tracking import health, TrackerStats

SOURCES = ('topic', 'device', 'file')
STALE_POLICIES = ('flag', 'omit')
TRACKING_KEYS = ('max_speed_mps', 'jump_tolerance_m', 'max_age_s', 'reacquire_frames',
                 'confirm_frames')


def _float_range(lo: float, hi: float) -> list[FloatingPointRange]:
    return [FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)]


class _Reader(threading.Thread):
    """Reads a cv2.VideoCapture off the executor; keeps only the newest frame."""

    def __init__(self, cap: cv2.VideoCapture, is_file: bool, pace_fps: float, file_fps: float,
                 loop: bool, stamp, file_start_s: float = 0.0):
        super().__init__(daemon=True, name='camera_node-reader')
        self._cap = cap
        self._is_file = is_file
        self._period = 1.0 / pace_fps if pace_fps > 0 else 0.0
        self._file_fps = file_fps
        self._index = 0              # file frames read
        self._file_start = file_start_s
        self._loop_offset = 0.0      # s of video time before the current pass of a looped file
        self._last_pos: float | None = None
        self.stamp_fallbacks = 0     # file frames without a usable container timestamp
        self._loop = loop
        self._stamp = stamp          # the node clock (s), for frame stamps
        self._lock = threading.Lock()
        self._consumed = threading.Event()
        self._consumed.set()
        self._halt = threading.Event()
        self._frame: tuple[np.ndarray, float, float] | None = None
        self.finished = False
        self.failures = 0

    def stop(self) -> None:
        self._halt.set()
        self._consumed.set()

    def take(self) -> tuple[np.ndarray, float, float] | None:
        """(frame, frame time s, capture stamp s) if a new frame is waiting, else None.

        For a file both are ``file_start_time_s`` + the frame's time in the video
        (CAP_PROP_POS_MSEC; after a loop, plus the length of the passes before); for a
        device, the node clock when the frame was grabbed."""
        with self._lock:
            item, self._frame = self._frame, None
        if item is not None:
            self._consumed.set()
        return item

    def run(self) -> None:
        next_t = None
        while not self._halt.is_set():
            if self._is_file:
                # a file is read at its own pace and never drops a frame
                self._consumed.wait()
                if self._halt.is_set():
                    break
                # pace on the steady clock (the node clock may be sim time)
                now = time.monotonic()
                if next_t is None or next_t < now - self._period:
                    next_t = now
                elif next_t > now:
                    self._halt.wait(next_t - now)
                next_t += self._period
            ok = self._cap.grab()
            # devices: the capture time is when grab() returned (before decoding)
            stamp = None if self._is_file else self._stamp()
            pos = self._cap.get(cv2.CAP_PROP_POS_MSEC) / 1000.0 if self._is_file else 0.0
            if ok:
                ok, frame = self._cap.retrieve()
            if not ok:
                if self._is_file and self._loop and self._index > 0:
                    self._cap.set(cv2.CAP_PROP_POS_FRAMES, 0)
                    self._loop_offset += (self._last_pos or 0.0) + 1.0 / self._file_fps
                    self._last_pos = None
                    continue
                if self._is_file:
                    self.finished = True
                    break
                self.failures += 1
                self._halt.wait(0.05)
                continue
            if self._is_file:
                # the frame's time in the file (its container timestamp), else index / fps
                if not math.isfinite(pos) or pos < 0 or (self._last_pos is not None
                                                          and pos <= self._last_pos):
                    self.stamp_fallbacks += 1
                    pos = (self._last_pos + 1.0 / self._file_fps if self._last_pos is not None
                           else 0.0)
                self._last_pos = pos
                stamp = self._file_start + self._loop_offset + pos
            t = stamp
            self._index += 1
            with self._lock:
                self._frame = (frame, t, stamp)
                self._consumed.clear()
        self._cap.release()


class CameraNode(Node):
    """The tracking node; ``kwargs`` go to ``rclpy.node.Node`` (context, overrides, ...)."""

    def __init__(self, **kwargs):
        super().__init__('camera_node', **kwargs)
        ro = True

        def declare(name, default, desc, ptype, read_only=ro, **rng):
            d = ParameterDescriptor(description=desc, type=ptype.value, read_only=read_only,
                                    **rng)
            return self.declare_parameter(name, default, d).value

        T = Parameter.Type
        source = declare('source', 'topic', "frame source: 'topic' | 'device' | 'file'",
                         T.STRING)
        image_topic = declare('image_topic', '/camera/image_raw',
                              'sensor_msgs/Image topic (source topic)', T.STRING)
        device = declare('device', '0', 'V4L2 index or path (source device)', T.STRING)
        cap_w = declare('capture_width', 0, 'requested device width, px (0 = default)', T.INTEGER,
                        integer_range=[IntegerRange(from_value=0, to_value=20000, step=1)])
        cap_h = declare('capture_height', 0, 'requested device height, px (0 = default)',
                        T.INTEGER,
                        integer_range=[IntegerRange(from_value=0, to_value=20000, step=1)])
        video_file = declare('video_file', '', 'video file (source file)', T.STRING)
        file_fps = declare('file_fps', 0.0, 'video file pace, Hz (0 = its own rate)', T.DOUBLE,
                           floating_point_range=_float_range(0.0, 1000.0))
        loop_file = declare('loop_file', False, 'restart the video file at its end', T.BOOL)
        file_start = declare('file_start_time_s', 0.0,
                             "stamp of a video file's time 0, s (stamps = this + frame time)",
                             T.DOUBLE, floating_point_range=_float_range(0.0, 1e10))
        stale = declare('stale_poses', 'flag',
                        "robots not measured in a frame, on /tracker/tracks: 'flag' | 'omit'",
                        T.STRING)
        config_file = declare('config_file', '',
                              "tracker/arena YAML ('' = packaged config/arena.yaml)", T.STRING)
        calibration_file = declare('calibration_file', '',
                                   "camera calibration file ('' = none)", T.STRING)
        focal_px = declare('focal_px', 0.0, "ideal camera focal length, px (0 = the config's)",
                           T.DOUBLE, floating_point_range=_float_range(0.0, 1e6))
        info_topic = declare('camera_info_topic', '',
                             "sensor_msgs/CameraInfo topic of the calibration ('' = none)",
                             T.STRING)
        self._frame_id = declare('frame_id', 'arena', 'frame_id of the published poses',
                                 T.STRING)
        poll_hz = declare('poll_rate_hz', 100.0, 'reader-thread poll rate, Hz', T.DOUBLE,
                          floating_point_range=_float_range(1.0, 1000.0))
        diag_s = declare('diagnostics_period_s', 1.0, 'diagnostics period, s', T.DOUBLE,
                         floating_point_range=_float_range(0.1, 60.0))
        if source not in SOURCES:
            raise ValueError(f'source={source!r} is not allowed: must be one of {SOURCES}')
        if stale not in STALE_POLICIES:
            raise ValueError(f'stale_poses={stale!r} is not allowed: must be one of '
                             f'{STALE_POLICIES}')
        self._omit_stale = stale == 'omit'
        self._file_start = file_start

        cfg = load_config(config_file or None)
        if focal_px > 0:
            cfg = replace(cfg, camera=CameraParams(focal_px=focal_px))
        tp = cfg.tracking
        declare('max_speed_mps', tp.max_speed_mps, 'fastest believable robot speed, m/s',
                T.DOUBLE, read_only=False, floating_point_range=_float_range(1e-6, 100.0))
        declare('jump_tolerance_m', tp.jump_tolerance_m, 'slack on the speed bound, m',
                T.DOUBLE, read_only=False, floating_point_range=_float_range(0.0, 10.0))
        declare('max_age_s', tp.max_age_s, 'oldest pose still reported, s', T.DOUBLE,
                read_only=False, floating_point_range=_float_range(1e-6, 1e6))
        declare('reacquire_frames', tp.reacquire_frames,
                'consistent rejected frames that move a track', T.INTEGER, read_only=False,
                integer_range=[IntegerRange(from_value=1, to_value=100000, step=1)])
        declare('confirm_frames', tp.confirm_frames,
                'consistent reads before a new track is published', T.INTEGER, read_only=False,
                integer_range=[IntegerRange(from_value=1, to_value=100000, step=1)])
        tracking = TrackingParams(**{k: self.get_parameter(k).value for k in TRACKING_KEYS})
        calib = load_calibration(calibration_file) if calibration_file else None
        self._tracker = ArenaTracker(cfg, calib)
        self._tracker.set_tracking(tracking)
        self._robots = cfg.robot_numbers
        self._stats = TrackerStats()
        self._unknown_total = 0
        self._last_frame: float | None = None
        self._last_result: FrameResult | None = None
        # camera_info: 'unused' (no topic, or a calibration file wins), 'waiting', 'received'
        self._info_state = 'waiting' if info_topic and not calibration_file else 'unused'
        self._info_key: tuple | None = None
        self._skipped = 0
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self._pub_poses = self.create_publisher(PoseArray, '/tracker/poses', qos.POSES)
        self._pub_tracks = self.create_publisher(TrackedPoses, '/tracker/tracks', qos.POSES)
        self._pub_robot = {r: self.create_publisher(PoseStamped, f'/robot_{r}/pose_tracked',
                                                    qos.POSES) for r in self._robots}
        self._pub_diag = self.create_publisher(DiagnosticArray, '/tracker/diagnostics',
                                               qos.DIAGNOSTICS)
        self._reader: _Reader | None = None
        if self._info_state == 'waiting':
            self.create_subscription(CameraInfo, info_topic, self._on_camera_info, qos.IMAGE)
        if source == 'topic':
            self._hardware = image_topic
            self.create_subscription(
                Image, image_topic, self._on_image, qos.IMAGE,
                qos_overriding_options=QoSOverridingOptions.with_default_policies())
        else:
            self._reader = self._open_capture(source, device, video_file, cap_w, cap_h,
                                              file_fps, loop_file)
            self.create_timer(1.0 / poll_hz, self._poll)
        self.create_timer(diag_s, self._publish_diagnostics)
        self.get_logger().info(
            f'tracking {len(self._robots)} robots from {source} {self._hardware!r}; '
            f'calibration: {calibration_file or "none"}; heights corrected: '
            f'{calib is not None or cfg.camera.focal_px is not None}'
            + (f'; waiting for {info_topic}' if self._info_state == 'waiting' else ''))
        if self._info_state != 'waiting':
            warning = intrinsics_warning(calib is not None, cfg.camera.focal_px)
            if warning:
                self.get_logger().warning(warning)

    # ------------------------------------------------------------------ sources
    def _open_capture(self, source, device, video_file, cap_w, cap_h, file_fps, loop):
        if source == 'file':
            if not video_file:
                raise ValueError("video_file='' is not allowed with source 'file'")
            cap = cv2.VideoCapture(video_file)
            self._hardware = video_file
        else:
            arg = int(device) if device.isdigit() else device
            cap = cv2.VideoCapture(arg, cv2.CAP_V4L2)
            self._hardware = device
            if cap_w:
                cap.set(cv2.CAP_PROP_FRAME_WIDTH, cap_w)
            if cap_h:
                cap.set(cv2.CAP_PROP_FRAME_HEIGHT, cap_h)
        if not cap.isOpened():
            raise ValueError(f'cannot open {source} {self._hardware!r}')
        own = cap.get(cv2.CAP_PROP_FPS) if source == 'file' else 0.0
        own = own if own and own > 0 and math.isfinite(own) else 30.0
        reader = _Reader(cap, source == 'file', file_fps or own, own, loop,
                         lambda: self.get_clock().now().nanoseconds * 1e-9, self._file_start)
        reader.start()
        return reader

    def _on_camera_info(self, msg: CameraInfo) -> None:
        key = (msg.width, msg.height, msg.distortion_model, tuple(msg.d), tuple(msg.k))
        if key == self._info_key:
            return
        try:
            calib = calibration_from_camera_info(*key)
        except ValueError as exc:
            self.get_logger().error(f'unusable camera_info: {exc}', throttle_duration_sec=5.0)
            return
        self._info_key = key
        self._info_state = 'received'
        self._tracker.set_calibration(calib)
        warning = intrinsics_warning(calib is not None, self._tracker.config.camera.focal_px)
        if warning:
            self.get_logger().warning(f'camera_info has an all-zero K: {warning}')
        self.get_logger().info(
            'camera_info: ' + ('uncalibrated (all-zero K)' if calib is None else
                               f'{msg.width}x{msg.height}, fx={msg.k[0]:.1f}, '
                               f'fy={msg.k[4]:.1f}, {msg.distortion_model}'))

    def _on_image(self, msg: Image) -> None:
        try:
            gray = image_to_gray(msg.encoding, msg.height, msg.width, msg.step, msg.data,
                                 msg.is_bigendian)
        except ValueError as exc:
            self.get_logger().warning(f'dropped a frame: {exc}', throttle_duration_sec=5.0)
            return
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        stamp = msg.header.stamp
        if t == 0.0:
            now = self.get_clock().now()
            t, stamp = now.nanoseconds * 1e-9, now.to_msg()
        self._process(gray, t, stamp)

    def _poll(self) -> None:
        item = self._reader.take() if self._reader is not None else None
        if item is None:
            return
        frame, t, stamp_s = item
        stamp = Time(nanoseconds=int(stamp_s * 1e9)).to_msg()
        self._process(frame, t, stamp)

    # ------------------------------------------------------------------ tracking and output
    def _process(self, frame: np.ndarray, t: float, stamp) -> None:
        if self._info_state == 'waiting':
            self._skipped += 1
            return
        result = self._tracker.process(frame, t)
        now = self.get_clock().now().nanoseconds * 1e-9
        self._last_frame = now
        self._last_result = result
        self._unknown_total += len(result.unknown_ids)
        self._stats.add(now, len(result.measurements), len(self._robots), result.rejected)
        arr = PoseArray()
        arr.header.stamp = stamp
        arr.header.frame_id = self._frame_id
        # only poses measured in this frame; a stale one is never republished here
        fresh = {p.robot: p for p in result.poses if p.detected}
        for r in self._robots:
            p = fresh.get(r)
            arr.poses.append(self._pose(p.x, p.y, p.yaw) if p is not None
                             else self._pose(math.nan, math.nan, math.nan))
        self._pub_poses.publish(arr)
        tracks = TrackedPoses()
        tracks.header = arr.header
        for p in result.poses:
            if p.detected or not self._omit_stale:
                tracks.poses.append(self._tracked(p, stamp))
        self._pub_tracks.publish(tracks)
        for p in fresh.values():
            msg = PoseStamped()
            msg.header = arr.header
            msg.pose = self._pose(p.x, p.y, p.yaw)
            self._pub_robot[p.robot].publish(msg)

    @staticmethod
    def _tracked(p, frame_stamp) -> TrackedPose:
        """A TrackedPose message of core pose ``p`` in the frame stamped ``frame_stamp``."""
        out = TrackedPose(robot_id=p.robot, marker_id=p.marker_id, x=float(p.x), y=float(p.y),
                          yaw=float(p.yaw), age_s=float(p.age_s), stale=not p.detected,
                          column=p.column, row=p.row, on_arena=p.on_arena)
        if p.detected:
            out.stamp = frame_stamp
        else:
            # the capture stamp of the frame it was measured in: this frame's minus its age
            ns = (frame_stamp.sec * 1_000_000_000 + frame_stamp.nanosec
                  - int(round(p.age_s * 1e9)))
            out.stamp = Time(nanoseconds=max(ns, 0)).to_msg()
        return out

    @staticmethod
    def _pose(x: float, y: float, yaw: float) -> Pose:
        pose = Pose()
        pose.position.x, pose.position.y = float(x), float(y)
        pose.position.z = 0.0 if math.isfinite(x) else math.nan
        qx, qy, qz, qw = yaw_to_quaternion(yaw)
        if not math.isfinite(yaw):
            qx = qy = math.nan
        pose.orientation.x, pose.orientation.y = qx, qy
        pose.orientation.z, pose.orientation.w = qz, qw
        return pose

    def _publish_diagnostics(self) -> None:
        now = self.get_clock().now()
        t = now.nanoseconds * 1e-9
        h = self._tracker.homography
        level, message = health(self._stats, h is not None, t, self._last_frame)
        if self._reader is not None and self._reader.finished:
            message = 'video file finished'
        elif self._info_state == 'waiting':
            message = 'waiting for camera_info'
        values = {
            'frame_rate_hz': f'{self._stats.frame_rate_hz():.2f}',
            'detection_rate': f'{self._stats.detection_rate():.3f}',
            'rejected_jumps': str(self._tracker.tracker.rejected_jumps),
            'frames': str(self._stats.frames),
            'unknown_ids': str(self._unknown_total),
            'homography': 'ok' if h is not None else 'missing',
            'homography_rms_px': f'{h.rms_px:.3f}' if h is not None else 'nan',
            'heights_corrected': str(self._tracker.knows_heights).lower(),
            'camera_info': self._info_state,
            'frames_skipped': str(self._skipped),
        }
        if self._reader is not None:
            values['read_failures'] = str(self._reader.failures)
            values['stamp_fallbacks'] = str(self._reader.stamp_fallbacks)
        ages = {p.robot: p.age_s for p in (self._last_result.poses if self._last_result else [])}
        for r in self._robots:
            values[f'robot_{r}_age_s'] = f'{ages[r]:.3f}' if r in ages else 'nan'
        status = DiagnosticStatus(level=bytes([level]), name='swarm_tracker: camera_node',
                                  message=message, hardware_id=str(self._hardware),
                                  values=[KeyValue(key=k, value=v) for k, v in values.items()])
        arr = DiagnosticArray()
        arr.header.stamp = now.to_msg()
        arr.status = [status]
        self._pub_diag.publish(arr)

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        changes = {p.name: p.value for p in params if p.name in TRACKING_KEYS}
        if not changes:
            return SetParametersResult(successful=True)
        current = {k: self.get_parameter(k).value for k in TRACKING_KEYS}
        current.update(changes)
        try:
            new = TrackingParams(**current)
        except (ValueError, TypeError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self._tracker.set_tracking(new)
        return SetParametersResult(successful=True)

    def destroy_node(self) -> None:
        """Stop the reader thread (if any), then destroy the node."""
        if self._reader is not None:
            self._reader.stop()
            self._reader.join(timeout=2.0)
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    """Entry point ``camera_node`` (the Jazzy pattern of demo_nodes_py's talker).

    Bad ROS arguments (a missing or corrupt ``--params-file``), a bad parameter or a bad file
    end it with one line on stderr and exit 2; an error once it runs prints its traceback.
    """
    from rclpy._rclpy_pybind11 import RCLError
    from rclpy.exceptions import ParameterException
    import yaml

    node = None
    try:
        try:
            rclpy.init(args=args)
            node = CameraNode()
        except (ValueError, OSError, yaml.YAMLError, ParameterException, RCLError) as exc:
            print(f'camera_node: error: {" ".join(str(exc).split())}', file=sys.stderr)
            raise SystemExit(2) from None
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
