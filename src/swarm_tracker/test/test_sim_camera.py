"""The simulator's camera (core.sim_camera) and CameraInfo fields <-> CameraCalibration."""

import math

import numpy as np
import pytest

from swarm_tracker.core.calibration import (
    calibration_from_camera_info,
    camera_info_fields,
    CameraCalibration,
)
from swarm_tracker.core.config import TrackerConfig
from swarm_tracker.core.image import image_array
from swarm_tracker.core.pipeline import ArenaTracker
from swarm_tracker.core.render import RenderSettings
from swarm_tracker.core.sim_camera import SimCamera

GREY = RenderSettings(color=False, noise_mode='pooled')


def test_camera_info_fields_of_a_pinhole_camera():
    k = np.array([[1350.0, 0.0, 959.5], [0.0, 1340.0, 539.5], [0.0, 0.0, 1.0]])
    f = camera_info_fields(CameraCalibration(k, np.zeros(5), (1920, 1080)))
    assert (f.width, f.height, f.distortion_model) == (1920, 1080, 'plumb_bob')
    assert f.k == (1350.0, 0.0, 959.5, 0.0, 1340.0, 539.5, 0.0, 0.0, 1.0)
    assert f.r == (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
    # P = [K | 0] for a monocular camera (sensor_msgs/CameraInfo.msg)
    assert f.p == (1350.0, 0.0, 959.5, 0.0, 0.0, 1340.0, 539.5, 0.0, 0.0, 0.0, 1.0, 0.0)
    assert f.d == (0.0,) * 5
    eight = camera_info_fields(CameraCalibration(k, np.arange(8) * 0.01, (1920, 1080)))
    assert eight.distortion_model == 'rational_polynomial' and len(eight.d) == 8
    with pytest.raises(ValueError, match='image_size'):
        camera_info_fields(CameraCalibration(k, np.zeros(5)))


def test_calibration_from_camera_info():
    k = (1000.0, 0.0, 320.0, 0.0, 1001.0, 240.0, 0.0, 0.0, 1.0)
    d = (-0.1, 0.02, 1e-3, -2e-3, 0.0)
    c = calibration_from_camera_info(640, 480, 'plumb_bob', d, k)
    assert c.image_size == (640, 480)
    assert c.camera_matrix[0, 0] == 1000.0 and c.camera_matrix[1, 1] == 1001.0
    assert c.camera_matrix[0, 2] == 320.0 and c.camera_matrix[1, 2] == 240.0
    assert c.dist_coeffs.tolist() == list(d)
    # uncalibrated (all-zero K, the CameraInfo convention)
    assert calibration_from_camera_info(640, 480, '', (), (0.0,) * 9) is None
    # no coefficients at all: no distortion, whatever the model string
    assert not calibration_from_camera_info(640, 480, '', (), k).has_distortion
    with pytest.raises(ValueError, match="distortion_model='equidistant'"):
        calibration_from_camera_info(640, 480, 'equidistant', (0.1, 0.0, 0.0, 0.0), k)
    with pytest.raises(ValueError, match='width=0'):
        calibration_from_camera_info(0, 0, 'plumb_bob', d, k)
    with pytest.raises(ValueError, match='k has 4 values'):
        calibration_from_camera_info(640, 480, 'plumb_bob', d, (1.0, 0.0, 0.0, 1.0))


def test_schedule_follows_sim_time():
    cam = SimCamera(TrackerConfig(), GREY, 0.5, np.random.default_rng(0), [1])
    t, frames = 0.0, []
    for _ in range(60):
        t += 0.05                      # sim time accumulates as World.step does
        if cam.due(t):
            frames.append(round(t, 6))
    # the first step, then every 10th step of 0.05 s (hand computed)
    assert frames == [0.05, 0.55, 1.05, 1.55, 2.05, 2.55]


def test_frame_is_the_synthetic_camera_frame_and_tracks_to_the_poses():
    rng = np.random.default_rng(3)
    poses = np.array([[0.25, 0.3, 0.4], [0.7, 0.55, -2.0], [0.45, 0.8, 3.0]])
    pattern = np.zeros((5, 5), bool)
    pattern[1, 2] = pattern[4, 0] = True
    cam = SimCamera(TrackerConfig(), GREY, 0.5, rng, [1, 2, 4], pattern)
    f = cam.frame(1.25, poses)
    assert (f.t, f.encoding, f.height, f.width, f.step) == (1.25, 'mono8', 1080, 1920, 1920)
    img = image_array(f.encoding, f.height, f.width, f.step, f.data)
    info = cam.camera_info()
    calib = calibration_from_camera_info(info.width, info.height, info.distortion_model,
                                         info.d, info.k)
    trk = ArenaTracker(TrackerConfig(), calib)
    result = trk.process(img, f.t)
    assert sorted(result.measurements) == [1, 2, 4] and not result.unknown_ids
    for (x, y, yaw), r in zip(poses, (1, 2, 4)):
        m = result.measurements[r]
        assert math.hypot(m.x - x, m.y - y) < 2e-3
        assert abs((m.yaw - yaw + math.pi) % (2 * math.pi) - math.pi) < math.radians(1.5)
    assert cam.frames == 1


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match='period_s=0'):
        SimCamera(TrackerConfig(), GREY, 0.0, np.random.default_rng(0), [1])
    with pytest.raises(ValueError, match=r'robots \[6, 7\] have no marker'):
        SimCamera(TrackerConfig(), GREY, 0.5, np.random.default_rng(0), range(1, 8))
