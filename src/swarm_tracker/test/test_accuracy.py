"""Accuracy on synthetic 1080p frames, no false ids, distortion, parallax, ROI tracking.

Renderer settings for the accuracy claims: conftest.ACCURACY_SETTINGS (1920 x 1080 BGR, blur
sigma 1.0 px, noise sigma 4, vignetting 0.25, light gradient 0.2, tilt 6 deg, roll 3 deg,
markers 35 mm above the floor, ~0.85 px per mm on the floor).
"""

from dataclasses import replace
import math

import cv2
import numpy as np
import pytest

from swarm_tracker.core.calibration import load_calibration, save_calibration
from swarm_tracker.core.config import CameraParams
from swarm_tracker.core.pipeline import ArenaTracker
from swarm_tracker.core.render import move_poses, random_poses, RenderSettings, SyntheticCamera

ROBOTS = (1, 2, 3, 4, 5)


def _errors(result, poses, robots):
    pos, yaw = [], []
    for (x, y, th), r in zip(poses, robots):
        m = result.measurements.get(r)
        if m is not None:
            pos.append(1000 * math.hypot(m.x - x, m.y - y))
            yaw.append(math.degrees(abs((m.yaw - th + math.pi) % (2 * math.pi) - math.pi)))
    return pos, yaw


@pytest.mark.slow
def test_accuracy_and_no_false_ids_over_random_poses(cfg, rng, accuracy_settings):
    pattern = rng.random((5, 5)) < 0.48            # red dots on vibrating tiles as clutter
    cam = SyntheticCamera(cfg, accuracy_settings, pattern)
    pos, yaw, shown, found = [], [], 0, 0
    for _ in range(30):
        k = int(rng.integers(3, 6))
        robots = sorted(rng.choice(ROBOTS, size=k, replace=False).tolist())
        poses = random_poses(k, rng)
        frame = cam.render(poses, rng, robots=robots)
        result = ArenaTracker(cfg, cam.calibration).process(frame, 0.0)
        assert set(result.measurements) <= set(robots)       # no robot that is not there
        assert result.unknown_ids == ()                      # no id outside the config
        assert result.homography is not None
        assert sorted(result.homography.marker_ids) == [0, 1, 2, 3]
        p, y = _errors(result, poses, robots)
        pos += p
        yaw += y
        shown += k
        found += len(p)
    pos, yaw = np.array(pos), np.array(yaw)
    print(f'{found}/{shown} poses; position error mean {pos.mean():.3f} mm, max '
          f'{pos.max():.3f} mm; yaw error mean {yaw.mean():.3f} deg, max {yaw.max():.3f} deg')
    assert found >= 100 and found / shown >= 0.97
    assert pos.mean() <= 2.0 and pos.max() <= 5.0
    assert yaw.mean() <= 1.0


def test_empty_arena_gives_no_robots(camera, cfg, rng):
    for _ in range(3):
        result = ArenaTracker(cfg, camera.calibration).process(camera.render(np.zeros((0, 3)),
                                                                              rng), 0.0)
        assert result.measurements == {} and result.poses == []
        assert result.unknown_ids == () and result.homography is not None


def test_uncorrected_heights_show_the_closed_form_parallax(cfg, gray_camera, rng):
    """Without intrinsics the marker is mapped to the floor: where the ray through it lands."""
    cam = gray_camera
    poses = random_poses(5, rng)
    frame = cam.render(poses, rng)
    centre = -cam.rotation.T @ cam.translation            # camera centre in the arena
    h = cfg.robot_markers.height_m
    plain = ArenaTracker(cfg).process(frame, 0.0)
    focal = ArenaTracker(replace(cfg, camera=CameraParams(focal_px=cam.settings.focal_px)))
    fixed = focal.process(frame, 0.0)
    assert not ArenaTracker(cfg).knows_heights and focal.knows_heights
    for (x, y, _), r in zip(poses, ROBOTS):
        s = centre[2] / (centre[2] - h)
        expect = centre[:2] + (np.array([x, y]) - centre[:2]) * s
        m = plain.measurements[r]
        assert math.hypot(m.x - expect[0], m.y - expect[1]) < 1e-3
        assert math.hypot(m.x - x, m.y - y) > 2e-3              # the error is real
        f = fixed.measurements[r]
        assert math.hypot(f.x - x, f.y - y) < 1e-3              # and focal_px removes it


@pytest.mark.slow
def test_lens_distortion_is_removed_with_a_calibration_file(cfg, rng, tmp_path):
    settings = RenderSettings(dist_coeffs=(-0.18, 0.06, 0.0005, -0.0003, 0.0), color=False,
                              blur_sigma_px=1.0, noise_sigma=4.0)
    cam = SyntheticCamera(cfg, settings)
    save_calibration(cam.calibration, tmp_path / 'cam.yaml')
    calib = load_calibration(tmp_path / 'cam.yaml')
    good, bad = [], []
    for _ in range(6):
        poses = random_poses(5, rng)
        frame = cam.render(poses, rng)
        good += _errors(ArenaTracker(cfg, calib).process(frame, 0.0), poses, ROBOTS)[0]
        with_k_only = replace(cfg, camera=CameraParams(focal_px=settings.focal_px))
        bad += _errors(ArenaTracker(with_k_only).process(frame, 0.0), poses, ROBOTS)[0]
    assert len(good) >= 28
    assert np.mean(good) <= 2.0 and np.max(good) <= 5.0
    assert np.mean(bad) > 3.0 * np.mean(good)          # distortion matters, and is corrected


def test_roi_tracking_follows_moving_robots(cfg, gray_camera, rng):
    cam = gray_camera
    c = replace(cfg, detection=replace(cfg.detection, full_search_period_s=0.5))
    trk = ArenaTracker(c, cam.calibration)
    poses = random_poses(5, rng, min_separation_m=0.06)
    full, found, err = [], 0, []
    for k in range(31):
        result = trk.process(cam.render(poses, rng), k / 30)
        full.append(result.full_search)
        p, _ = _errors(result, poses, ROBOTS)
        found += len(p)
        err += p
        assert result.rejected == 0
        poses = move_poses(poses, 1 / 30, 0.05, rng)
    # a full search on the first frame and every 0.5 s (15 frames at 30 fps) after it
    assert [k for k, f in enumerate(full) if f] == [0, 15, 30]
    assert found >= 0.97 * 31 * 5 and np.max(err) <= 5.0


def test_an_impossible_jump_is_rejected_and_counted(cfg, gray_camera, rng):
    cam = gray_camera
    c = replace(cfg, detection=replace(cfg.detection, roi_tracking=False),
                tracking=replace(cfg.tracking, confirm_frames=1))
    trk = ArenaTracker(c, cam.calibration)
    poses = np.array([[0.2, 0.2, 0.0], [0.5, 0.5, 1.0], [0.8, 0.3, 2.0], [0.3, 0.8, -1.0],
                      [0.7, 0.7, 3.0]])
    seen = []
    for k in range(6):
        shown = poses.copy()
        if k == 3:
            shown[1, :2] = (0.5, 0.9)          # robot 2 appears 0.4 m away within 1/30 s
        result = trk.process(cam.render(shown, rng), k / 30)
        p2 = next(p for p in result.poses if p.robot == 2)
        seen.append((p2.detected, round(p2.y, 2), result.rejected))
    assert seen[3] == (False, 0.5, 1)          # rejected: the old pose, one frame old
    assert all(s == (True, 0.5, 0) for i, s in enumerate(seen) if i != 3)
    assert trk.tracker.rejected_jumps == 1


def test_tracker_reads_its_frame_size_from_the_frame(cfg):
    small = RenderSettings(width=1280, height=720, focal_px=900.0, color=False, noise_sigma=2.0,
                           blur_sigma_px=0.6, plate_m=0.045)
    c = replace(cfg, robot_markers=replace(cfg.robot_markers, size_m=0.035))
    cam = SyntheticCamera(c, small)
    rng = np.random.default_rng(5)
    poses = random_poses(5, rng)
    big = SyntheticCamera(c, RenderSettings(color=False, plate_m=0.045)).calibration
    with pytest.raises(ValueError, match='aspect ratio'):
        ArenaTracker(c, replace_size(big, (1000, 1000))).process(cam.render(poses, rng), 0.0)
    result = ArenaTracker(c, cam.calibration).process(cam.render(poses, rng), 0.0)
    assert max(_errors(result, poses, ROBOTS)[0]) < 5.0


def replace_size(calib, size):
    from swarm_tracker.core.calibration import CameraCalibration
    return CameraCalibration(calib.camera_matrix, calib.dist_coeffs, size)


def test_a_plain_aruco_detector_reads_the_real_arenas_markers_from_a_frame(cfg, gray_camera,
                                                                            rng):
    """The frames of the accuracy claims show the real arena's markers where the poses put them.

    Checked with OpenCV's own detector (not the tracker): the four corner markers 0-3 and the
    real robots' markers (data/real-calibration: robots 1-5 carry 10, 11, 6, 39, 14), each robot
    marker's centre within 1.5 px of its pose projected at the marker height.
    """
    poses = random_poses(5, rng)
    frame = gray_camera.render(poses, rng)
    detector = cv2.aruco.ArucoDetector(
        cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50), cv2.aruco.DetectorParameters())
    corners, ids, _ = detector.detectMarkers(frame)
    found = {int(i): c.reshape(4, 2).mean(axis=0) for i, c in zip(ids.ravel(), corners)}
    assert sorted(found) == [0, 1, 2, 3, 6, 10, 11, 14, 39]
    h = cfg.robot_markers.height_m
    for (x, y, _), marker in zip(poses, (10, 11, 6, 39, 14)):
        expected = gray_camera.project(np.array([[x, y, h]]))[0]
        assert np.hypot(*(found[marker] - expected)) < 1.5, marker


def test_after_a_gap_in_the_frames_the_whole_frame_is_searched(cfg, gray_camera, rng):
    # every track older than max_age_s leaves no window to search: the next frame is searched
    # whole (not only at the next periodic full search), so the robots are found at once
    trk = ArenaTracker(cfg, gray_camera.calibration)
    poses = random_poses(5, rng)
    frame = gray_camera.render(poses, rng)
    first = trk.process(frame, 0.0)
    second = trk.process(frame, 0.1)
    assert first.full_search and not second.full_search
    late = trk.process(frame, 0.1 + 2 * cfg.tracking.max_age_s)
    assert late.full_search and late.detected_robots == ROBOTS
    assert max(_errors(late, poses, ROBOTS)[0]) < 2.0
