"""Robot pose (x, y, yaw) from a marker's arena-plane corners, and the tile under a robot.

The corners of a detected marker, mapped to the arena plane at the marker's height, form a
square. Its centre is the mean of the four corners (exact in the plane, unlike the image mean
under perspective). Its orientation is the least-squares rotation (2-D Procrustes) that takes the
model square onto the measured one, so all four corners vote.
"""

from __future__ import annotations

import math

import numpy as np

# model corners in the marker frame (x right, y to the top edge), OpenCV order; unit half-size
_MODEL = np.array([[-1.0, 1.0], [1.0, 1.0], [1.0, -1.0], [-1.0, -1.0]])


def wrap_angle(a: float | np.ndarray) -> float | np.ndarray:
    """Angle(s) wrapped to [-pi, pi)."""
    return (np.asarray(a) + math.pi) % (2 * math.pi) - math.pi


def marker_poses(corners_arena: np.ndarray, yaw_offset_rad: float = 0.0) -> np.ndarray:
    """Poses (k, 3) = (x, y, yaw) of markers from their arena corners (k, 4, 2).

    ``yaw`` is the direction the marker's top edge faces plus ``yaw_offset_rad``, wrapped to
    [-pi, pi).
    """
    c = np.asarray(corners_arena, dtype=np.float64).reshape(-1, 4, 2)
    centre = c.mean(axis=1)
    d = c - centre[:, None, :]
    # rotation theta maximising sum <R m, d>: tan theta = sum(m x d) / sum(m . d)
    cross = np.sum(_MODEL[:, 0] * d[..., 1] - _MODEL[:, 1] * d[..., 0], axis=1)
    dot = np.sum(_MODEL[:, 0] * d[..., 0] + _MODEL[:, 1] * d[..., 1], axis=1)
    theta = np.arctan2(cross, dot)
    yaw = wrap_angle(theta + math.pi / 2 + yaw_offset_rad)
    return np.column_stack([centre, yaw])


def tile_of(x: float | np.ndarray, y: float | np.ndarray, size_m: float = 1.0,
            tiles_per_side: int = 5) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Tile (column, row) under arena point(s) (x, y), and whether the point is on the arena.

    column = floor(x / tile), row = tiles - 1 - floor(y / tile): rows count from the edge where
    y is largest (the convention of the real data's world.txt). Points outside [0, size) give
    ``inside`` False (their column/row are clipped to the grid, not a magic value).
    """
    tile = size_m / tiles_per_side
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    col = np.floor(x / tile).astype(np.int64)
    row_from_y0 = np.floor(y / tile).astype(np.int64)
    inside = (col >= 0) & (col < tiles_per_side) & (row_from_y0 >= 0) & (
        row_from_y0 < tiles_per_side)
    col = np.clip(col, 0, tiles_per_side - 1)
    row = tiles_per_side - 1 - np.clip(row_from_y0, 0, tiles_per_side - 1)
    return col, row, inside


def yaw_to_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of the rotation by ``yaw`` about +z."""
    return 0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0)
