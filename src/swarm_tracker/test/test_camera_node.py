"""Node tier: camera_node in-process on a private rclpy Context, fed synthetic frames."""

import math
import time

import cv2
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseArray, PoseStamped
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from sensor_msgs.msg import Image

from swarm_msgs.msg import TrackedPoses
from swarm_tracker import qos
from swarm_tracker.camera_node import CameraNode
from swarm_tracker.core.calibration import save_calibration
from swarm_tracker.core.image import encode_image
from swarm_tracker.core.render import random_poses

pytestmark = pytest.mark.ros


class _Graph:
    """A private context with the node under test and a helper node that feeds and listens."""

    def __init__(self, domain, overrides):
        self.ctx = Context()
        rclpy.init(context=self.ctx, domain_id=domain)
        self.node = CameraNode(context=self.ctx, parameter_overrides=overrides)
        self.helper = rclpy.create_node('camera_node_test', context=self.ctx)
        self.poses, self.robot1, self.diag, self.tracks = [], [], [], []
        self.helper.create_subscription(PoseArray, '/tracker/poses', self.poses.append,
                                        qos.POSES)
        self.helper.create_subscription(TrackedPoses, '/tracker/tracks', self.tracks.append,
                                        qos.POSES)
        self.helper.create_subscription(PoseStamped, '/robot_1/pose_tracked',
                                        self.robot1.append, qos.POSES)
        self.helper.create_subscription(DiagnosticArray, '/tracker/diagnostics',
                                        self.diag.append, qos.DIAGNOSTICS)
        self.pub = self.helper.create_publisher(Image, '/camera/image_raw', qos.IMAGE)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.ex.add_node(self.helper)

    def spin(self, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.ex.spin_once(timeout_sec=0.01)

    def close(self):
        self.ex.shutdown()
        self.node.destroy_node()
        self.helper.destroy_node()
        rclpy.try_shutdown(context=self.ctx)


def _check_pose_array(arr, poses, robots=(1, 2, 3, 4, 5)):
    assert arr.header.frame_id == 'arena' and len(arr.poses) == len(robots)
    for p, (x, y, yaw) in zip(arr.poses, poses):
        assert math.hypot(p.position.x - x, p.position.y - y) < 2e-3
        got = 2 * math.atan2(p.orientation.z, p.orientation.w)
        assert abs((got - yaw + math.pi) % (2 * math.pi) - math.pi) < math.radians(2)


def test_image_topic_to_pose_array(gray_camera, rng, tmp_path, ros_domain):
    cal = tmp_path / 'cam.yaml'
    save_calibration(gray_camera.calibration, cal)
    poses = random_poses(5, rng)
    enc, h, w, step, data = encode_image(gray_camera.render(poses, rng))
    g = _Graph(ros_domain, [Parameter('calibration_file', value=str(cal)),
                            Parameter('diagnostics_period_s', value=0.2)])
    try:
        sent = 0
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline and (len(g.poses) < 3 or not g.diag or not g.robot1):
            msg = Image(encoding=enc, height=h, width=w, step=step, data=data)
            msg.header.stamp.sec = 100 + sent
            g.pub.publish(msg)
            sent += 1
            g.spin(0.05)
        assert len(g.poses) >= 3, f'{len(g.poses)} PoseArrays for {sent} frames'
        _check_pose_array(g.poses[-1], poses)
        assert g.poses[-1].header.stamp.sec >= 100
        r1 = g.robot1[-1]
        dx, dy = r1.pose.position.x - poses[0, 0], r1.pose.position.y - poses[0, 1]
        assert math.hypot(dx, dy) < 2e-3
        status = g.diag[-1].status[0]
        values = {kv.key: kv.value for kv in status.values}
        assert status.level == b'\x00' and values['homography'] == 'ok'
        assert values['heights_corrected'] == 'true' and values['rejected_jumps'] == '0'
        assert float(values['detection_rate']) == 1.0

        # run-time tracking parameters: range-checked, then handed to the core
        bad = g.node.set_parameters([Parameter('max_speed_mps', value=-1.0)])[0]
        assert not bad.successful
        ok = g.node.set_parameters([Parameter('max_age_s', value=0.25)])[0]
        assert ok.successful and g.node._tracker.tracker.params.max_age_s == 0.25
        bad = g.node.set_parameters([Parameter('reacquire_frames', value=0)])[0]
        assert not bad.successful and 'reacquire_frames' in bad.reason
        assert g.node._tracker.tracker.params.reacquire_frames == 5
    finally:
        g.close()


def test_robots_not_seen_are_nan(gray_camera, rng, ros_domain):
    poses = random_poses(2, rng)
    enc, h, w, step, data = encode_image(gray_camera.render(poses, rng, robots=[2, 4]))
    g = _Graph(ros_domain, [Parameter('focal_px', value=gray_camera.settings.focal_px)])
    try:
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline and len(g.poses) < 2:
            g.pub.publish(Image(encoding=enc, height=h, width=w, step=step, data=data))
            g.spin(0.05)
        arr = g.poses[-1]
        seen = [not math.isnan(p.position.x) for p in arr.poses]
        assert seen == [False, True, False, True, False]
        assert math.hypot(arr.poses[1].position.x - poses[0, 0],
                          arr.poses[1].position.y - poses[0, 1]) < 2e-3   # focal_px: corrected
        assert g.node._tracker.knows_heights
    finally:
        g.close()


def _write_video(path, frames, fps):
    """Grey 1080p frames into a lossless (FFV1) video file at ``fps``."""
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*'FFV1'), fps, (1920, 1080))
    assert writer.isOpened()
    for frame in frames:
        writer.write(cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR))
    writer.release()


def test_video_file_source(gray_camera, rng, tmp_path, ros_domain):
    video = tmp_path / 'run.avi'
    poses = random_poses(5, rng)
    _write_video(video, [gray_camera.render(poses, rng)] * 4, 10.0)
    cal = tmp_path / 'cam.yaml'
    save_calibration(gray_camera.calibration, cal)
    g = _Graph(ros_domain, [Parameter('source', value='file'),
                            Parameter('video_file', value=str(video)),
                            Parameter('file_fps', value=50.0),
                            Parameter('calibration_file', value=str(cal))])
    try:
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline and len(g.poses) < 4:
            g.spin(0.05)
        assert len(g.poses) == 4                        # every frame of the file, no drops
        _check_pose_array(g.poses[-1], poses)
    finally:
        g.close()


@pytest.mark.parametrize('stale_poses', ['flag', 'omit'])
def test_video_stamps_are_frame_times_and_a_hidden_robot_is_stale(gray_camera, rng, tmp_path,
                                                                   ros_domain, stale_poses):
    # 9 frames at 7.5 fps; robot 2 is off the frames 3, 4, 5 (hidden for k = 3 frames)
    fps, start, hidden = 7.5, 1000.0, (3, 4, 5)
    video = tmp_path / 'hidden.avi'
    poses = random_poses(3, rng, min_separation_m=0.08)
    rows = [[0, 2] if k in hidden else [0, 1, 2] for k in range(9)]
    _write_video(video, [gray_camera.render(poses[r], rng, robots=[[1, 2, 3][i] for i in r])
                         for r in rows], fps)
    cal = tmp_path / 'cam.yaml'
    save_calibration(gray_camera.calibration, cal)
    g = _Graph(ros_domain, [Parameter('source', value='file'),
                            Parameter('video_file', value=str(video)),
                            Parameter('file_fps', value=30.0),
                            Parameter('file_start_time_s', value=start),
                            Parameter('stale_poses', value=stale_poses),
                            Parameter('calibration_file', value=str(cal))])
    try:
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline and (len(g.poses) < 9 or len(g.tracks) < 9):
            g.spin(0.05)
        assert len(g.poses) == 9 and len(g.tracks) == 9
        frame_time = [start + k / fps for k in range(9)]        # what the writer was given
        for k, (arr, tracks) in enumerate(zip(g.poses, g.tracks)):
            for stamp in (arr.header.stamp, tracks.header.stamp):
                assert stamp.sec + stamp.nanosec * 1e-9 == pytest.approx(frame_time[k],
                                                                         abs=1e-6)
            x2 = arr.poses[1].position.x
            by = {p.robot_id: p for p in tracks.poses}
            if k == 0:
                assert all(math.isnan(p.position.x) for p in arr.poses)   # not yet confirmed
                assert not tracks.poses
            elif k in hidden:
                assert math.isnan(x2)                                # never republished
                if stale_poses == 'omit':
                    assert 2 not in by
                else:
                    p2 = by[2]
                    assert p2.stale and p2.age_s == pytest.approx((k - 2) / fps, abs=1e-6)
                    assert (p2.stamp.sec + p2.stamp.nanosec * 1e-9
                            == pytest.approx(frame_time[2], abs=1e-6))
                    assert math.hypot(p2.x - poses[1, 0], p2.y - poses[1, 1]) < 2e-3
                assert not by[1].stale and by[1].age_s == 0.0
            else:
                assert math.hypot(x2 - poses[1, 0], arr.poses[1].position.y - poses[1, 1]) < 2e-3
                assert not by[2].stale and by[2].stamp == arr.header.stamp
        assert g.node._reader.stamp_fallbacks == 0           # every stamp from the container
    finally:
        g.close()


def test_bad_source_is_refused(ros_domain):
    ctx = Context()
    rclpy.init(context=ctx, domain_id=ros_domain)
    try:
        with pytest.raises(ValueError, match="source='usb'"):
            CameraNode(context=ctx, parameter_overrides=[Parameter('source', value='usb')])
        with pytest.raises(ValueError, match='cannot open file'):
            CameraNode(context=ctx, parameter_overrides=[
                Parameter('source', value='file'), Parameter('video_file', value='/nope.avi')])
        with pytest.raises(ValueError, match='cannot open device'):
            CameraNode(context=ctx, parameter_overrides=[
                Parameter('source', value='device'), Parameter('device', value='/dev/nope9')])
    finally:
        rclpy.try_shutdown(context=ctx)



def test_calibration_from_the_camera_info_topic(gray_camera, rng, ros_domain):
    from sensor_msgs.msg import CameraInfo

    from swarm_tracker.core.calibration import camera_info_fields

    poses = random_poses(3, rng)
    enc, h, w, step, data = encode_image(gray_camera.render(poses, rng, robots=[1, 2, 3]))
    g = _Graph(ros_domain, [Parameter('camera_info_topic', value='/camera/camera_info'),
                            Parameter('diagnostics_period_s', value=0.2)])
    info_pub = g.helper.create_publisher(CameraInfo, '/camera/camera_info', qos.IMAGE_OUT)
    try:
        # frames before any camera_info are skipped, not tracked without the intrinsics
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline and g.node._skipped < 2:
            g.pub.publish(Image(encoding=enc, height=h, width=w, step=step, data=data))
            g.spin(0.05)
        assert g.node._skipped >= 2 and not g.poses
        g.spin(0.3)
        values = {kv.key: kv.value for kv in g.diag[-1].status[0].values}
        assert values['camera_info'] == 'waiting' and int(values['frames_skipped']) >= 2
        f = camera_info_fields(gray_camera.calibration)
        info = CameraInfo(width=f.width, height=f.height, distortion_model=f.distortion_model,
                          d=list(f.d), k=list(f.k), r=list(f.r), p=list(f.p))
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline and len(g.poses) < 2:
            info_pub.publish(info)
            g.spin(0.05)
            g.pub.publish(Image(encoding=enc, height=h, width=w, step=step, data=data))
            g.spin(0.05)
        assert len(g.poses) >= 2 and g.node._tracker.knows_heights
        _check_pose_array(g.poses[-1], poses)
        assert all(math.isnan(p.position.x) for p in g.poses[-1].poses[3:])
    finally:
        g.close()
