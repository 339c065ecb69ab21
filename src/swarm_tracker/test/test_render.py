"""The synthetic overhead camera: pure, its noise as specified, markers where projected."""

import numpy as np
import pytest

from swarm_tracker.core.config import TrackerConfig
from swarm_tracker.core.detection import MarkerDetector, to_gray
from swarm_tracker.core.render import random_poses, RenderSettings, SyntheticCamera

POSES = np.array([[0.2, 0.3, 0.4], [0.7, 0.6, -2.0], [0.5, 0.85, 1.6]])


@pytest.fixture(scope='module')
def quiet():
    return SyntheticCamera(TrackerConfig(), RenderSettings(color=False, noise_sigma=0.0))


def test_same_generator_same_frame(gray_camera):
    a = gray_camera.render(POSES, np.random.default_rng(7))
    b = gray_camera.render(POSES, np.random.default_rng(7))
    c = gray_camera.render(POSES, np.random.default_rng(8))
    assert a.shape == (1080, 1920) and a.dtype == np.uint8
    np.testing.assert_array_equal(a, b)
    assert np.any(a != c)


def test_noise_has_the_stated_sigma(quiet):
    cfg = TrackerConfig()
    noisy = SyntheticCamera(cfg, RenderSettings(color=False, noise_sigma=4.0))
    clean = quiet.render(POSES, np.random.default_rng(0)).astype(float)
    diff = noisy.render(POSES, np.random.default_rng(1)).astype(float) - clean
    # Gaussian sigma 4 plus rounding (variance 1/12): std sqrt(16 + 1/12) = 4.01
    assert diff.std() == pytest.approx(4.01, abs=0.05)
    assert abs(diff.mean()) < 0.05


def test_pooled_noise_changes_per_frame():
    cam = SyntheticCamera(TrackerConfig(), RenderSettings(color=False, noise_mode='pooled'))
    rng = np.random.default_rng(3)
    a, b = cam.render(POSES, rng).astype(int), cam.render(POSES, rng).astype(int)
    assert np.mean(a != b) > 0.5


def test_markers_appear_where_the_camera_projects_them(quiet):
    rng = np.random.default_rng(4)
    poses = random_poses(5, rng)
    cfg = TrackerConfig()
    det = MarkerDetector(cfg.dictionary, cfg.detection).detect(to_gray(quiet.render(poses, rng)))
    expect = quiet.marker_image_corners(poses)        # cv2.projectPoints of the 3-D corners
    for (robot, marker), corners in zip(cfg.robot_markers.ids, expect):
        k = list(det.ids).index(marker)
        got = det.corners[k]
        # the detected square is shrunk by < 1 px about its centre (the adaptive threshold's
        # offset moves the black/white boundary into the black); the centre is unbiased
        assert np.max(np.linalg.norm(got - corners, axis=1)) < 1.2
        assert np.linalg.norm(got.mean(axis=0) - corners.mean(axis=0)) < 0.15


def test_bgr_output_and_settings_validation():
    cam = SyntheticCamera(TrackerConfig(), RenderSettings(width=640, height=360, focal_px=450.0))
    img = cam.render(POSES[:1], np.random.default_rng(0))
    assert img.shape == (360, 640, 3)
    with pytest.raises(ValueError, match='noise_mode'):
        RenderSettings(noise_mode='pink')
    with pytest.raises(ValueError, match='plate_m'):
        SyntheticCamera(TrackerConfig(), RenderSettings(plate_m=0.01))
    with pytest.raises(ValueError, match='robots has 1 entries for 3 poses'):
        cam.render(POSES, np.random.default_rng(0), robots=[1])
