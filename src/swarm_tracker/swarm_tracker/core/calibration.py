"""Camera intrinsics and lens distortion: the optional calibration file, and point undistortion.

Two file formats are read:

- the ROS ``camera_calibration`` YAML (what ``cameracalibrator`` writes and ``camera_info_manager``
  reads): ``image_width``, ``image_height``, ``camera_matrix: {rows, cols, data}``,
  ``distortion_coefficients: {rows, cols, data}`` (plumb_bob / OpenCV k1 k2 p1 p2 [k3 ...]);
- OpenCV ``FileStorage`` YAML/XML/JSON with ``camera_matrix`` (or ``K``) and
  ``distortion_coefficients`` (or ``dist_coeffs``/``D``), and optional ``image_width``/``height``.

``camera_info_fields`` and ``calibration_from_camera_info`` convert to and from the fields of a
sensor_msgs/CameraInfo (a simulated camera publishes its calibration with its frames).

Undistortion is done on the detected marker corners (``undistort_points``), not on whole frames:
the result is the same for the poses and costs microseconds instead of a full-frame remap.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import cv2
import numpy as np
import yaml


@dataclass(frozen=True, eq=False)
class CameraCalibration:
    """Pinhole intrinsics ``camera_matrix`` (3x3, px) and OpenCV ``dist_coeffs`` for a frame size.

    ``image_size`` is (width, height) in px, or None when unknown (then no rescaling is done).
    """

    camera_matrix: np.ndarray
    dist_coeffs: np.ndarray
    image_size: tuple[int, int] | None = None

    def __post_init__(self) -> None:
        k = np.asarray(self.camera_matrix, dtype=np.float64)
        if k.shape != (3, 3):
            raise ValueError(f'camera_matrix has shape {k.shape}: must be 3 x 3')
        if not (np.all(np.isfinite(k)) and k[0, 0] > 0 and k[1, 1] > 0 and k[2, 2] == 1.0):
            raise ValueError(f'camera_matrix={k.tolist()} is not allowed: need fx, fy > 0 and '
                             'a last row (0, 0, 1)')
        d = np.asarray(self.dist_coeffs, dtype=np.float64).ravel()
        if d.size not in (0, 4, 5, 8, 12, 14) or not np.all(np.isfinite(d)):
            raise ValueError(f'dist_coeffs={d.tolist()} is not allowed: need 0, 4, 5, 8, 12 or 14 '
                             'finite values')
        object.__setattr__(self, 'camera_matrix', k)
        object.__setattr__(self, 'dist_coeffs', d)
        if self.image_size is not None:
            w, h = (int(v) for v in self.image_size)
            if w < 1 or h < 1:
                raise ValueError(f'image_size={self.image_size} is not allowed: must be positive')
            object.__setattr__(self, 'image_size', (w, h))

    @property
    def has_distortion(self) -> bool:
        """True when any distortion coefficient is non-zero."""
        return bool(np.any(self.dist_coeffs != 0.0))

    @classmethod
    def from_focal(cls, focal_px: float, width: int, height: int) -> 'CameraCalibration':
        """Ideal camera: ``focal_px``, principal point at the image centre, no distortion."""
        k = np.array([[focal_px, 0.0, (width - 1) / 2.0],
                      [0.0, focal_px, (height - 1) / 2.0],
                      [0.0, 0.0, 1.0]])
        return cls(k, np.zeros(5), (int(width), int(height)))

    def for_size(self, width: int, height: int) -> 'CameraCalibration':
        """These intrinsics for frames of ``width`` x ``height`` (scaled if the size differs).

        Raises:
            ValueError: when the aspect ratio differs (a crop, not a scaling).
        """
        if self.image_size is None or self.image_size == (width, height):
            return self
        w0, h0 = self.image_size
        sx, sy = width / w0, height / h0
        if abs(sx - sy) > 1e-3 * max(sx, sy):
            raise ValueError(f'calibration image_size={self.image_size} does not scale to '
                             f'{width}x{height}: the aspect ratio differs')
        k = self.camera_matrix.copy()
        # pixel centres: u' + 0.5 = s (u + 0.5)
        k[0, 0] *= sx
        k[1, 1] *= sy
        k[0, 2] = sx * (k[0, 2] + 0.5) - 0.5
        k[1, 2] = sy * (k[1, 2] + 0.5) - 0.5
        k[0, 1] *= sx
        return CameraCalibration(k, self.dist_coeffs, (width, height))


def undistort_points(points: np.ndarray, calib: CameraCalibration) -> np.ndarray:
    """Distorted image points (..., 2) -> ideal pinhole points in the same ``camera_matrix``."""
    pts = np.asarray(points, dtype=np.float64)
    if not calib.has_distortion or pts.size == 0:
        return pts.copy()
    flat = pts.reshape(-1, 1, 2)
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-9)
    out = cv2.undistortPoints(flat, calib.camera_matrix, calib.dist_coeffs, R=None,
                              P=calib.camera_matrix, criteria=crit)
    return out.reshape(pts.shape)


def distort_points(points: np.ndarray, calib: CameraCalibration) -> np.ndarray:
    """Inverse of ``undistort_points``: ideal pinhole points (..., 2) to distorted image points."""
    pts = np.asarray(points, dtype=np.float64)
    if not calib.has_distortion or pts.size == 0:
        return pts.copy()
    k = calib.camera_matrix
    flat = pts.reshape(-1, 2)
    xn = (flat[:, 0] - k[0, 2] - k[0, 1] * (flat[:, 1] - k[1, 2]) / k[1, 1]) / k[0, 0]
    yn = (flat[:, 1] - k[1, 2]) / k[1, 1]
    obj = np.stack([xn, yn, np.ones_like(xn)], axis=1).reshape(-1, 1, 3)
    img, _ = cv2.projectPoints(obj, np.zeros(3), np.zeros(3), k, calib.dist_coeffs)
    return img.reshape(pts.shape)


@dataclass(frozen=True, eq=False)
class CameraInfoFields:
    """The fields of a sensor_msgs/CameraInfo for a calibrated pinhole camera.

    ``k`` (3x3), ``r`` (3x3, identity: a monocular camera), ``p`` (3x4 = [K | 0]) row-major;
    ``d`` the plumb_bob (k1, k2, p1, p2, k3) or rational_polynomial (8) coefficients.
    """

    width: int
    height: int
    distortion_model: str
    d: tuple[float, ...]
    k: tuple[float, ...]
    r: tuple[float, ...]
    p: tuple[float, ...]


def camera_info_fields(calib: CameraCalibration) -> CameraInfoFields:
    """The CameraInfo fields of ``calib`` (which must know its image size)."""
    if calib.image_size is None:
        raise ValueError('calibration has no image_size: CameraInfo needs width and height')
    d = tuple(float(v) for v in calib.dist_coeffs)
    if len(d) in (0, 4, 5):
        d = (d + (0.0,) * 5)[:5]
        model = 'plumb_bob'
    elif len(d) == 8:
        model = 'rational_polynomial'
    else:
        raise ValueError(f'dist_coeffs has {len(d)} values: CameraInfo takes plumb_bob (5) or '
                         'rational_polynomial (8)')
    k = calib.camera_matrix
    p = np.hstack([k, np.zeros((3, 1))])
    w, h = calib.image_size
    return CameraInfoFields(int(w), int(h), model, d, tuple(float(v) for v in k.ravel()),
                            tuple(float(v) for v in np.eye(3).ravel()),
                            tuple(float(v) for v in p.ravel()))



DISTORTION_MODELS = ('plumb_bob', 'rational_polynomial')


def calibration_from_camera_info(width: int, height: int, distortion_model: str,
                                 d: Sequence[float], k: Sequence[float]
                                 ) -> CameraCalibration | None:
    """The calibration in the fields of a sensor_msgs/CameraInfo; None if it is uncalibrated.

    An all-zero ``k`` means an uncalibrated camera (the CameraInfo convention). ``d`` is read
    as OpenCV's coefficients for 'plumb_bob' (5) and 'rational_polynomial' (8); an empty
    ``d`` (any model) means no distortion.

    Raises:
        ValueError: for another distortion model (e.g. 'equidistant', a fisheye), or bad
            values.
    """
    kk = np.asarray(k, dtype=np.float64).ravel()
    if kk.size != 9:
        raise ValueError(f'k has {kk.size} values: must be 9 (3 x 3, row-major)')
    if not np.any(kk):
        return None
    dd = np.asarray(d, dtype=np.float64).ravel()
    if dd.size and distortion_model not in DISTORTION_MODELS:
        raise ValueError(f'distortion_model={distortion_model!r} is not supported: must be one '
                         f'of {DISTORTION_MODELS}')
    if int(width) < 1 or int(height) < 1:
        raise ValueError(f'width={width}, height={height} is not allowed: the CameraInfo of a '
                         'calibrated camera must give its image size')
    return CameraCalibration(kk.reshape(3, 3), dd if dd.size else np.zeros(5),
                             (int(width), int(height)))


def _matrix(node: object, key: str, path: Path) -> np.ndarray:
    if isinstance(node, dict) and 'data' in node:
        data = np.asarray(node['data'], dtype=np.float64)
        rows, cols = node.get('rows'), node.get('cols')
        if rows is not None and cols is not None:
            if data.size != int(rows) * int(cols):
                raise ValueError(f'{path}: {key}: {data.size} values for {rows} x {cols}')
            data = data.reshape(int(rows), int(cols))
        return data
    if isinstance(node, (list, tuple)):
        return np.asarray(node, dtype=np.float64)
    raise ValueError(f'{path}: {key}: expected {{rows, cols, data}} or a list, got {node!r}')


def load_calibration(path: str | Path) -> CameraCalibration:
    """Read a camera calibration file (ROS camera_calibration YAML or OpenCV FileStorage).

    Raises:
        FileNotFoundError: when the file does not exist.
        ValueError: naming the file and the missing or bad key.
    """
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f'calibration file {str(p)!r} does not exist')
    text = p.read_text(errors='replace')
    if text.lstrip().startswith('%YAML') or p.suffix.lower() in ('.xml', '.json'):
        return _load_filestorage(p)
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ValueError(f'{p}: not valid YAML: {exc}') from None
    if not isinstance(data, dict):
        raise ValueError(f'{p}: expected a mapping at the top level')
    if 'camera_matrix' not in data:
        raise ValueError(f'{p}: camera_matrix: missing key')
    k = _matrix(data['camera_matrix'], 'camera_matrix', p).reshape(3, 3)
    d = (_matrix(data['distortion_coefficients'], 'distortion_coefficients', p).ravel()
         if 'distortion_coefficients' in data else np.zeros(5))
    size = None
    if 'image_width' in data and 'image_height' in data:
        size = (int(data['image_width']), int(data['image_height']))
    try:
        return CameraCalibration(k, d, size)
    except ValueError as exc:
        raise ValueError(f'{p}: {exc}') from None


def _load_filestorage(p: Path) -> CameraCalibration:
    fs = cv2.FileStorage(str(p), cv2.FILE_STORAGE_READ)
    try:
        if not fs.isOpened():
            raise ValueError(f'{p}: OpenCV cannot read it')

        def first(*names: str) -> np.ndarray | None:
            for n in names:
                node = fs.getNode(n)
                if not node.empty():
                    m = node.mat()
                    return m if m is not None else np.asarray(node.real())
            return None

        k = first('camera_matrix', 'K', 'cameraMatrix')
        if k is None:
            raise ValueError(f'{p}: camera_matrix: missing key')
        d = first('distortion_coefficients', 'dist_coeffs', 'D', 'distCoeffs')
        w, h = fs.getNode('image_width'), fs.getNode('image_height')
        size = (int(w.real()), int(h.real())) if not (w.empty() or h.empty()) else None
    finally:
        fs.release()
    try:
        return CameraCalibration(np.asarray(k).reshape(3, 3),
                                 np.zeros(5) if d is None else np.asarray(d).ravel(), size)
    except ValueError as exc:
        raise ValueError(f'{p}: {exc}') from None


def save_calibration(calib: CameraCalibration, path: str | Path,
                     camera_name: str = 'overhead') -> None:
    """Write ``calib`` in the ROS camera_calibration YAML format."""
    w, h = calib.image_size if calib.image_size is not None else (0, 0)
    d = calib.dist_coeffs
    data = {
        'image_width': int(w),
        'image_height': int(h),
        'camera_name': camera_name,
        'camera_matrix': {'rows': 3, 'cols': 3,
                          'data': [float(v) for v in calib.camera_matrix.ravel()]},
        'distortion_model': 'plumb_bob' if d.size <= 5 else 'rational_polynomial',
        'distortion_coefficients': {'rows': 1, 'cols': int(d.size),
                                    'data': [float(v) for v in d]},
    }
    Path(path).write_text(yaml.safe_dump(data, sort_keys=False))


# Position error without intrinsics, measured on swarm_tracker.testing.webcam frames (1080p,
# 1.65 m, k1 = -0.12; benchmarks/bench_tracker.py --nuisances, docs/tracking.md): mean / max mm.
ERROR_NO_INTRINSICS_MM = (13.0, 19.6)
ERROR_FOCAL_ONLY_MM = (6.3, 7.1)


def intrinsics_warning(calibrated: bool, focal_px: float | None) -> str | None:
    """The start-up warning for a camera without (full) intrinsics, or None when calibrated."""
    if calibrated:
        return None
    if focal_px is None:
        mean, worst = ERROR_NO_INTRINSICS_MM
        return ('no camera intrinsics (no calibration_file, camera_info_topic or focal_px): '
                'marker heights and lens distortion are not corrected; expected position '
                f'error ~{mean:g} mm mean, {worst:g} mm max (measured on the test renderer)')
    mean, worst = ERROR_FOCAL_ONLY_MM
    return (f'only focal_px={focal_px:g} is known (no calibration_file or camera_info_topic): '
            'lens distortion is not corrected; expected position error '
            f'~{mean:g} mm mean, {worst:g} mm max with a webcam-like lens (test renderer)')
