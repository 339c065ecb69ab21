"""Calibration files (ROS YAML, OpenCV FileStorage), rescaling, point undistortion."""

import cv2
import numpy as np
import pytest

from swarm_tracker.core.calibration import (
    CameraCalibration,
    distort_points,
    load_calibration,
    save_calibration,
    undistort_points,
)

K = np.array([[1400.0, 0.0, 950.0], [0.0, 1390.0, 545.0], [0.0, 0.0, 1.0]])
D = np.array([-0.12, 0.05, 0.001, -0.0005, 0.0])


def test_ros_yaml_round_trip(tmp_path):
    p = tmp_path / 'cam.yaml'
    save_calibration(CameraCalibration(K, D, (1920, 1080)), p)
    c = load_calibration(p)
    np.testing.assert_array_equal(c.camera_matrix, K)
    np.testing.assert_array_equal(c.dist_coeffs, D)
    assert c.image_size == (1920, 1080) and c.has_distortion


def test_opencv_filestorage(tmp_path):
    p = tmp_path / 'cam.yml'
    fs = cv2.FileStorage(str(p), cv2.FILE_STORAGE_WRITE)
    fs.write('image_width', 1280)
    fs.write('image_height', 720)
    fs.write('camera_matrix', K)
    fs.write('distortion_coefficients', D.reshape(1, 5))
    fs.release()
    c = load_calibration(p)
    np.testing.assert_allclose(c.camera_matrix, K)
    np.testing.assert_allclose(c.dist_coeffs, D)
    assert c.image_size == (1280, 720)


def test_bad_files_name_the_problem(tmp_path):
    p = tmp_path / 'x.yaml'
    p.write_text('image_width: 3\n')
    with pytest.raises(ValueError, match='camera_matrix: missing key'):
        load_calibration(p)
    with pytest.raises(FileNotFoundError):
        load_calibration(tmp_path / 'none.yaml')
    with pytest.raises(ValueError, match='camera_matrix'):
        CameraCalibration(np.eye(3) * -1, D)


def test_for_size_scales_about_pixel_centres():
    c = CameraCalibration(K, D, (1920, 1080)).for_size(960, 540)
    # hand: f' = f / 2, c' = (c + 0.5) / 2 - 0.5
    assert c.camera_matrix[0, 0] == 700.0 and c.camera_matrix[1, 1] == 695.0
    assert c.camera_matrix[0, 2] == pytest.approx(474.75)
    assert c.camera_matrix[1, 2] == pytest.approx(272.25)
    with pytest.raises(ValueError, match='aspect ratio'):
        CameraCalibration(K, D, (1920, 1080)).for_size(1000, 1000)


def test_undistort_inverts_the_brown_conrady_model():
    k1, k2, p1, p2, k3 = D
    xn = np.array([-0.5, 0.0, 0.3, 0.6])
    yn = np.array([0.3, -0.2, 0.25, -0.3])
    r2 = xn ** 2 + yn ** 2
    radial = 1 + k1 * r2 + k2 * r2 ** 2 + k3 * r2 ** 3
    xd = xn * radial + 2 * p1 * xn * yn + p2 * (r2 + 2 * xn ** 2)
    yd = yn * radial + p1 * (r2 + 2 * yn ** 2) + 2 * p2 * xn * yn
    distorted = np.stack([K[0, 0] * xd + K[0, 2], K[1, 1] * yd + K[1, 2]], axis=1)
    ideal = np.stack([K[0, 0] * xn + K[0, 2], K[1, 1] * yn + K[1, 2]], axis=1)
    c = CameraCalibration(K, D)
    np.testing.assert_allclose(undistort_points(distorted, c), ideal, atol=1e-6)
    np.testing.assert_allclose(distort_points(ideal, c), distorted, atol=1e-6)


def test_no_distortion_is_the_identity():
    c = CameraCalibration.from_focal(1000.0, 640, 480)
    pts = np.array([[[1.0, 2.0], [3.0, 4.0]]])
    np.testing.assert_array_equal(undistort_points(pts, c), pts)
    assert c.camera_matrix[0, 2] == 319.5 and c.camera_matrix[1, 2] == 239.5
