"""Marker corners, homography fit, plane lifting, poses from corners, tiles (closed forms)."""

import math

import numpy as np
import pytest

from swarm_tracker.core.config import CornerMarker, CornerMarkers
from swarm_tracker.core.homography import apply_homography, fit_homography, marker_corners
from swarm_tracker.core.pose import marker_poses, tile_of, wrap_angle, yaw_to_quaternion


def test_marker_corners_upright_and_facing_x():
    # yaw 90 deg: top edge faces +y, corners TL, TR, BR, BL as seen with +y up
    c = marker_corners(0.5, 0.4, math.pi / 2, 0.1)
    np.testing.assert_allclose(c, [[0.45, 0.45], [0.55, 0.45], [0.55, 0.35], [0.45, 0.35]],
                               atol=1e-12)
    # yaw 0: top edge faces +x, so the first two corners lie on x = 0.55
    c = marker_corners(0.5, 0.4, 0.0, 0.1)
    np.testing.assert_allclose(c, [[0.55, 0.45], [0.55, 0.35], [0.45, 0.35], [0.45, 0.45]],
                               atol=1e-12)


def _layout():
    return CornerMarkers(size_m=0.05, min_visible=3, markers=(
        CornerMarker(0, -0.035, -0.035), CornerMarker(1, 1.035, -0.035, 0.0),
        CornerMarker(2, 1.035, 1.035, 180.0), CornerMarker(3, -0.035, 1.035, -90.0)))


# an image-from-arena homography made by hand: scale ~900 px/m, y flipped, some perspective
H_TRUE = np.array([[880.0, 35.0, 520.0], [20.0, -905.0, 1000.0], [0.02, -0.03, 1.0]])


def _image_corners(layout, h):
    ids = [m.id for m in layout.markers]
    corners = np.stack([apply_homography(h, marker_corners(m.x, m.y, math.radians(m.yaw_deg),
                                                           layout.size_m))
                        for m in layout.markers])
    return ids, corners


def test_fit_recovers_a_known_homography():
    layout = _layout()
    ids, corners = _image_corners(layout, H_TRUE)
    h = fit_homography(ids, corners, layout)
    # (findHomography's solver is good to ~1e-4 px here)
    assert h is not None and h.rms_px < 1e-3
    np.testing.assert_allclose(h.image_from_arena, H_TRUE / H_TRUE[2, 2], rtol=1e-5, atol=1e-6)
    # points round-trip through the fitted mapping
    pts = np.array([[0.1, 0.2], [0.9, 0.7]])
    np.testing.assert_allclose(h.to_arena(apply_homography(H_TRUE, pts)), pts, atol=1e-7)


def test_fit_needs_min_visible_markers_and_ignores_other_ids():
    layout = _layout()
    ids, corners = _image_corners(layout, H_TRUE)
    assert fit_homography(ids[:2], corners[:2], layout) is None
    extra_ids = ids[:3] + [17]
    extra = np.concatenate([corners[:3], corners[:1] + 100.0])
    h = fit_homography(extra_ids, extra, layout)
    assert h is not None and h.marker_ids == (0, 1, 2)


def test_plane_lift_matches_the_camera_geometry(gray_camera):
    """The decomposed floor homography lifted to z = h equals the camera's own plane map."""
    cam = gray_camera
    layout = cam.config.corner_markers
    ids, corners = _image_corners(layout, cam.image_from_plane(0.0))
    h = fit_homography(ids, corners, layout, cam.camera_matrix)
    for z in (0.035, 0.1):
        expected = cam.image_from_plane(z)
        got = h.image_from_plane(z)
        pts = np.array([[0.0, 0.0], [0.5, 0.5], [1.0, 0.2], [0.3, 1.0]])
        np.testing.assert_allclose(apply_homography(got, pts), apply_homography(expected, pts),
                                   atol=1e-3)
    # without a camera matrix heights cannot be lifted
    h0 = fit_homography(ids, corners, layout)
    assert not h0.knows_heights
    assert h0.image_from_plane(0.035) is h0.image_from_arena


def _square(x, y, yaw, s):
    # hand-built: corners TL, TR, BR, BL of a square whose top edge faces yaw
    fwd = np.array([math.cos(yaw), math.sin(yaw)])          # towards the top edge
    right = np.array([math.sin(yaw), -math.cos(yaw)])        # fwd rotated by -90 deg
    c = np.array([x, y])
    h = s / 2
    return np.array([c + h * fwd - h * right, c + h * fwd + h * right,
                     c - h * fwd + h * right, c - h * fwd - h * right])


@pytest.mark.parametrize('yaw', [0.0, 0.3, math.pi / 2, 2.5, -3.0, -math.pi / 4])
def test_marker_poses_closed_form(yaw):
    sq = _square(0.3, 0.7, yaw, 0.025)
    x, y, got = marker_poses(sq[None])[0]
    assert x == pytest.approx(0.3, abs=1e-12) and y == pytest.approx(0.7, abs=1e-12)
    assert wrap_angle(got - yaw) == pytest.approx(0.0, abs=1e-12)
    # offset is added
    assert wrap_angle(marker_poses(sq[None], 0.5)[0, 2] - yaw - 0.5) == pytest.approx(0.0,
                                                                                     abs=1e-12)


def test_marker_pose_yaw_is_the_least_squares_rotation():
    # one corner pulled outwards along the diagonal does not move the estimated rotation
    sq = _square(0.0, 0.0, 0.7, 0.02)
    sq[0] *= 1.3
    got = marker_poses(sq[None])[0, 2]
    assert got == pytest.approx(0.7, abs=1e-12)


@pytest.mark.parametrize('x, y, col, row, inside', [
    (0.05, 0.95, 0, 0, True), (0.05, 0.05, 0, 4, True), (0.99, 0.5, 4, 2, True),
    (0.2, 0.2, 1, 3, True), (0.1999, 0.8001, 0, 0, True), (0.5, 0.39, 2, 3, True),
    (1.0, 0.5, 4, 2, False), (-0.01, 0.5, 0, 2, False), (0.5, 1.2, 2, 0, False),
])
def test_tile_of_world_txt_convention(x, y, col, row, inside):
    c, r, ok = tile_of(x, y)
    assert (int(c), int(r), bool(ok)) == (col, row, inside)


def test_tile_of_vectorised():
    c, r, ok = tile_of(np.array([0.1, 0.9]), np.array([0.1, 0.9]))
    assert c.tolist() == [0, 4] and r.tolist() == [4, 0] and ok.all()


@pytest.mark.parametrize('yaw, q', [(0.0, (0, 0, 0, 1)), (math.pi, (0, 0, 1, 0)),
                                    (math.pi / 2, (0, 0, math.sqrt(0.5), math.sqrt(0.5)))])
def test_yaw_to_quaternion(yaw, q):
    assert yaw_to_quaternion(yaw) == pytest.approx(q, abs=1e-12)
