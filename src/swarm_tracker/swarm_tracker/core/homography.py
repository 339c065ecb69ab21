"""The image-to-arena homography from the corner markers, and planes above the floor.

The corner markers lie on the floor (z = 0). Their 4 x k image corners and their known arena
positions give the floor homography ``image_from_arena`` by least squares. A robot's marker sits
``height_m`` above the floor; under perspective it appears displaced away from the image point
below the camera (about height / camera height x distance from that point: ~15 mm at the arena
edge for 35 mm markers seen from 1.6 m). When the camera matrix is known, the homography is
decomposed into the camera pose (``K^-1 H ~ [r1 r2 t]``) and the homography of the plane
z = h is ``H_h = H + (h / lambda) K r3 e3^T``, which removes that error. Without a camera matrix
only the floor plane is available and heights are ignored.

All image points here are ideal pinhole points (undistorted when a calibration is in use).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Sequence

import cv2
import numpy as np

from .config import CornerMarkers


def marker_corners(x: float | np.ndarray, y: float | np.ndarray, yaw: float | np.ndarray,
                   size_m: float) -> np.ndarray:
    """Arena positions (..., 4, 2) of a marker's corners, in OpenCV's order.

    OpenCV returns a marker's corners clockwise from its top-left in the marker's own image
    (top-left, top-right, bottom-right, bottom-left). ``yaw`` is the direction the top edge
    faces, from +x towards +y (rad); ``(x, y)`` is the marker centre.
    """
    x, y, yaw = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float),
                                    np.asarray(yaw, float))
    h = size_m / 2.0
    model = np.array([[-h, h], [h, h], [h, -h], [-h, -h]])   # marker frame: x right, y to top
    theta = yaw - math.pi / 2.0
    c, s = np.cos(theta)[..., None], np.sin(theta)[..., None]
    px = x[..., None] + c * model[:, 0] - s * model[:, 1]
    py = y[..., None] + s * model[:, 0] + c * model[:, 1]
    return np.stack([px, py], axis=-1)


def apply_homography(h: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Map points (..., 2) through the 3x3 homography ``h``."""
    pts = np.asarray(points, dtype=np.float64)
    flat = pts.reshape(-1, 2)
    q = flat @ h[:, :2].T + h[:, 2]
    return (q[:, :2] / q[:, 2:3]).reshape(pts.shape)


@dataclass(frozen=True, eq=False)
class ArenaHomography:
    """The floor homography, optionally with the camera pose that lifts it to other planes.

    Attributes:
        image_from_arena: 3x3, arena (x, y, z = 0) in m -> image px.
        rms_px: RMS reprojection error of the corner points used (px).
        marker_ids: the corner marker ids it was fitted to.
        camera_matrix: 3x3 or None; with it, ``lift`` is the (1 / lambda) K r3 column of the
            plane homographies.
    """

    image_from_arena: np.ndarray
    rms_px: float
    marker_ids: tuple[int, ...]
    camera_matrix: np.ndarray | None = None
    lift: np.ndarray | None = None

    @property
    def knows_heights(self) -> bool:
        """True when points above the floor can be mapped (a camera matrix was given)."""
        return self.lift is not None

    def image_from_plane(self, z: float = 0.0) -> np.ndarray:
        """Homography arena (x, y) on the plane at height ``z`` -> image px.

        Without a camera matrix, ``z`` is ignored (the floor homography is returned).
        """
        if z == 0.0 or self.lift is None:
            return self.image_from_arena
        h = self.image_from_arena.copy()
        h[:, 2] += z * self.lift
        return h

    def to_arena(self, image_points: np.ndarray, z: float = 0.0) -> np.ndarray:
        """Image points (..., 2) -> arena (x, y) on the plane at height ``z``."""
        return apply_homography(np.linalg.inv(self.image_from_plane(z)), image_points)

    def to_image(self, arena_points: np.ndarray, z: float = 0.0) -> np.ndarray:
        """Arena points (..., 2) on the plane at height ``z`` -> image px."""
        return apply_homography(self.image_from_plane(z), arena_points)

    def px_per_m(self, x: float, y: float, z: float = 0.0) -> float:
        """Local image scale (px per arena metre) around (x, y, z)."""
        d = 0.01
        p = self.to_image(np.array([[x, y], [x + d, y], [x, y + d]]), z)
        return float(0.5 * (np.linalg.norm(p[1] - p[0]) + np.linalg.norm(p[2] - p[0])) / d)


def _camera_lift(h: np.ndarray, k: np.ndarray) -> np.ndarray:
    """The column (1 / lambda) K r3 for H ~ K [r1 r2 t] (r3 = r1 x r2, z towards the camera)."""
    b = np.linalg.solve(k, h)
    n1, n2 = np.linalg.norm(b[:, 0]), np.linalg.norm(b[:, 1])
    lam = 2.0 / (n1 + n2)
    if b[2, 2] * lam < 0:          # the arena origin must lie in front of the camera
        lam = -lam
    r1, r2 = lam * b[:, 0], lam * b[:, 1]
    u, _, vt = np.linalg.svd(np.column_stack([r1, r2, np.cross(r1, r2)]))
    r = u @ vt
    if np.linalg.det(r) < 0:
        r = -r
    return (k @ r[:, 2]) / lam


def fit_homography(ids: Sequence[int], corners: np.ndarray, corner_cfg: CornerMarkers,
                   camera_matrix: np.ndarray | None = None) -> ArenaHomography | None:
    """Fit the floor homography to the detected corner markers.

    Args:
        ids: detected marker ids (k,); ids that are not corner markers are ignored.
        corners: their image corners (k, 4, 2), undistorted, px.
        corner_cfg: the corner marker layout.
        camera_matrix: optional 3x3; enables ``ArenaHomography.image_from_plane(z != 0)``.

    Returns:
        The homography, or None when fewer than ``corner_cfg.min_visible`` corner markers were
        seen (each id used once).
    """
    layout = {m.id: m for m in corner_cfg.markers}
    img, arena, used = [], [], []
    for i, mid in enumerate(np.asarray(ids).ravel()):
        m = layout.get(int(mid))
        if m is None or int(mid) in used:
            continue
        used.append(int(mid))
        img.append(np.asarray(corners[i], dtype=np.float64).reshape(4, 2))
        arena.append(marker_corners(m.x, m.y, math.radians(m.yaw_deg), corner_cfg.size_m))
    if len(used) < corner_cfg.min_visible:
        return None
    src = np.concatenate(arena)
    dst = np.concatenate(img)
    h, _ = cv2.findHomography(src, dst, 0)
    if h is None or not np.all(np.isfinite(h)):
        return None
    h = h / h[2, 2]
    rms = float(np.sqrt(np.mean(np.sum((apply_homography(h, src) - dst) ** 2, axis=1))))
    lift = None
    k = None
    if camera_matrix is not None:
        k = np.asarray(camera_matrix, dtype=np.float64)
        lift = _camera_lift(h, k)
    return ArenaHomography(h, rms, tuple(used), k, lift)
