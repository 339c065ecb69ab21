"""Tracking you can trust: stale poses flagged, confirmed identities, the roster dictionary."""

from dataclasses import replace
import math

import cv2
import numpy as np
import pytest

from swarm_tracker.core.config import TrackingParams
from swarm_tracker.core.detection import hamming_min_distance, MarkerDetector, roster_dictionary
from swarm_tracker.core.pipeline import ArenaTracker
from swarm_tracker.core.render import random_poses
from swarm_tracker.core.tracking import Measurement, PoseTracker

ROBOTS = (1, 2, 3, 4, 5)


def test_a_robot_hidden_for_k_frames_is_stale_in_them_and_not_republished(cfg, gray_camera,
                                                                           rng):
    trk = ArenaTracker(cfg, gray_camera.calibration)
    poses = random_poses(5, rng, min_separation_m=0.06)
    hidden = range(3, 3 + 4)                       # robot 2 is off the frames 3..6 (k = 4)
    for k in range(9):
        shown = [i for i in range(5) if not (i == 1 and k in hidden)]
        frame = gray_camera.render(poses[shown], rng, robots=[ROBOTS[i] for i in shown])
        t = 10.0 + k / 10
        res = trk.process(frame, t)
        by = {p.robot: p for p in res.poses}
        if k == 0:
            assert by == {}                        # first reads are tentative, not reported
            continue
        if k in hidden:
            p2 = by[2]
            # the last measured pose, stale, with its own stamp (frame 2) and age
            assert not p2.detected and p2.stamp == pytest.approx(10.2)
            assert p2.age_s == pytest.approx(t - 10.2)
            assert 2 not in res.measurements
        else:
            assert by[2].detected and by[2].stamp == t and by[2].age_s == 0.0
        others = [by[r] for r in ROBOTS if r != 2]
        assert all(p.detected and p.stamp == t for p in others)


def test_a_pose_older_than_max_age_is_not_reported(cfg):
    tr = PoseTracker([1], TrackingParams(max_age_s=0.3, confirm_frames=1))
    tr.update(0.0, {1: Measurement(1, 10, 0.5, 0.5, 0.0)})
    assert [(p.detected, p.age_s) for p in tr.update(0.2, {})] == [(False, 0.2)]
    assert tr.update(0.31, {}) == []


def test_a_single_misread_id_never_becomes_a_track():
    tr = PoseTracker([1, 2], TrackingParams(confirm_frames=2))
    # robot 2's id read once at (0.8, 0.2) (a misread of another marker), never again
    assert tr.update(0.0, {1: Measurement(1, 10, 0.3, 0.3, 0.0),
                           2: Measurement(2, 11, 0.8, 0.2, 0.0)}) == []
    for k in range(1, 6):
        poses = tr.update(k / 10, {1: Measurement(1, 10, 0.3, 0.3 + 0.001 * k, 0.0)})
        assert [p.robot for p in poses] == [1]
    # misread ids flickering across the arena never agree with each other: no track
    for k, (x, y) in enumerate([(0.1, 0.9), (0.9, 0.1), (0.5, 0.9), (0.1, 0.1)]):
        poses = tr.update(1.0 + k / 10, {2: Measurement(2, 11, x, y, 0.0)})
        assert 2 not in [p.robot for p in poses]
    assert tr.unconfirmed_restarts == 4


def test_a_marker_shown_in_one_frame_only_is_never_reported(cfg, gray_camera, rng):
    every = replace(cfg, detection=replace(cfg.detection, full_search_period_s=0.0))
    trk = ArenaTracker(every, gray_camera.calibration)
    poses = random_poses(5, rng, min_separation_m=0.06)
    for k in range(6):
        n = 5 if k == 2 else 4                     # robot 5's marker in frame 2 only
        res = trk.process(gray_camera.render(poses[:n], rng), k / 10)
        assert 5 not in [p.robot for p in res.poses]
        if k == 2:
            assert 5 in res.measurements           # it was read, and held back
        if k >= 1:
            assert [p.robot for p in res.poses] == [1, 2, 3, 4]


def test_roster_dictionary_corrects_more_bits_with_the_same_ids(cfg):
    full = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50)
    assert full.maxCorrectionBits == 1             # int(1 * 0.6) = 0: nothing corrected at 0.6
    ids = [0, 1, 2, 3, 10, 11, 6, 39, 14]
    d, id_of = roster_dictionary('DICT_4X4_50', ids)
    bits = [full.getBitsFromByteList(full.bytesList[i:i + 1], 4) for i in sorted(ids)]
    # brute force over pairs and rotations, independently of hamming_min_distance
    brute = min(int(np.sum(bits[i] != np.rot90(bits[j], k))) for i in range(len(bits))
                for j in range(len(bits)) for k in range(4) if i != j or k)
    assert hamming_min_distance(bits) == brute == 5
    assert d.maxCorrectionBits == 2 and list(id_of) == sorted(ids)
    # a marker with 2 flipped bits is read as itself, with its original id
    det = MarkerDetector('DICT_4X4_50', replace(cfg.detection, linear_gamma=1.0), ids)
    img = cv2.aruco.generateImageMarker(full, 39, 6 * 20, borderBits=1)
    for r, c in ((1, 1), (3, 2)):                  # inner cells (row, col) of the 4 x 4 bits
        y, x = (r + 1) * 20, (c + 1) * 20
        img[y:y + 20, x:x + 20] = 255 - img[y:y + 20, x:x + 20]
    frame = np.full((240, 240), 255, np.uint8)
    frame[60:180, 60:180] = img
    assert list(det.detect(frame).ids) == [39]
    plain = MarkerDetector('DICT_4X4_50', replace(cfg.detection, linear_gamma=1.0,
                                                  roster_dictionary=False), ids)
    assert 39 not in list(plain.detect(frame).ids)
    assert det.corrected_bits == 2 and plain.corrected_bits == 1


def test_error_correction_rate_below_one_corrects_nothing_in_dict_4x4_50(cfg):
    det = MarkerDetector('DICT_4X4_50', replace(cfg.detection, roster_dictionary=False,
                                                error_correction_rate=0.6))
    assert det.max_correction_bits == 1 and det.corrected_bits == math.floor(1 * 0.6) == 0


def test_the_intrinsics_warning_names_what_is_missing_and_the_error():
    from swarm_tracker.core.calibration import (
        ERROR_FOCAL_ONLY_MM,
        ERROR_NO_INTRINSICS_MM,
        intrinsics_warning,
    )
    assert intrinsics_warning(True, None) is None and intrinsics_warning(True, 900.0) is None
    none = intrinsics_warning(False, None)
    assert 'no camera intrinsics' in none and f'{ERROR_NO_INTRINSICS_MM[0]:g} mm' in none
    focal = intrinsics_warning(False, 1350.0)
    assert 'focal_px=1350' in focal and f'{ERROR_FOCAL_ONLY_MM[0]:g} mm' in focal
    assert 'distortion' in focal
