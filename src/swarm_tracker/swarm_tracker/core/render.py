"""A synthetic overhead camera: renders the arena, the corner markers and the robots.

Pure: a frame depends only on the robot poses, the settings and the ``numpy.random.Generator``
handed in (for sensor noise). The camera is a pinhole at ``camera_height_m`` above the floor,
looking at ``target`` with a tilt off the vertical and a roll, optionally with lens distortion.

What is drawn:
- the floor: light tiles with darker gaps (the frame struts), a dark surround, and a red dot on
  each vibrating tile when a fill pattern is given (as in the paper's set-up photo);
- the corner markers, flat on the floor, on white plates (the ArUco quiet zone);
- each robot as a dark box ``body_length_m`` x ``body_width_m`` x ``marker_height`` whose top
  carries a white plate and the robot's marker; the marker centre is the robot pose (x, y) at
  the height ``config.robot_markers.height_m``, and its top edge faces the robot's heading
  (``yaw`` minus ``config.robot_markers.yaw_offset_deg``);
- then uneven light (vignetting and a linear gradient), Gaussian blur (the optics), lens
  distortion, Gaussian sensor noise, and 8-bit quantisation.

Markers and robots are drawn by supersampling a window around each (``supersample`` x
``supersample`` samples per pixel, area-averaged), so their edges are anti-aliased with the
exact pixel coverage: the ground truth is sub-pixel exact, which is what an accuracy test needs.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Sequence

import cv2
import numpy as np

from .calibration import CameraCalibration
from .config import TrackerConfig
from .homography import marker_corners

NOISE_MODES = ('fresh', 'pooled')
_POOL_PAD = 64


def _bgr(name: str, value: Sequence[float]) -> tuple[float, float, float]:
    v = tuple(float(c) for c in value)
    if len(v) != 3 or not all(0.0 <= c <= 255.0 for c in v):
        raise ValueError(f'{name}={value!r} is not allowed: must be 3 values (B, G, R) '
                         'in [0, 255]')
    return v  # type: ignore[return-value]


@dataclass(frozen=True)
class RenderSettings:
    """Camera and scene of the synthetic overhead view.

    Camera: ``width`` x ``height`` px, ``focal_px``, principal point at the image centre, the
    optical axis through arena point ``target_x``, ``target_y`` from ``camera_height_m`` above
    the floor, tilted ``tilt_deg`` off the vertical towards azimuth ``tilt_azimuth_deg``, rolled
    ``roll_deg`` about the axis; ``dist_coeffs`` (k1, k2, p1, p2, k3) of OpenCV's model.
    Image: ``blur_sigma_px`` (Gaussian), ``noise_sigma`` (grey levels, Gaussian),
    ``vignette`` (relative darkening at the image corners), ``light_gradient`` (relative change
    of light across the image width), ``color`` (BGR or a single grey channel).
    ``noise_mode``: 'fresh' draws new noise for every pixel of every frame (exact, ~25 ms grey /
    ~80 ms BGR at 1080p); 'pooled' draws one noise field once (from the first frame's rng) and
    uses a random shift and sign of it per frame (~3 ms; for a simulator's live camera).
    """

    width: int = 1920
    height: int = 1080
    focal_px: float = 1350.0
    camera_height_m: float = 1.6
    target_x: float = 0.5
    target_y: float = 0.5
    tilt_deg: float = 6.0
    tilt_azimuth_deg: float = -60.0
    roll_deg: float = 3.0
    dist_coeffs: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0)
    blur_sigma_px: float = 0.8
    noise_sigma: float = 3.0
    vignette: float = 0.25
    light_gradient: float = 0.2
    color: bool = True
    noise_mode: str = 'fresh'
    supersample: int = 4
    floor_px_per_m: float = 1000.0
    body_length_m: float = 0.033
    body_width_m: float = 0.025
    plate_m: float = 0.033
    corner_plate_ratio: float = 1.4
    tile_bgr: tuple[float, float, float] = (212.0, 216.0, 218.0)
    gap_bgr: tuple[float, float, float] = (150.0, 150.0, 155.0)
    surround_bgr: tuple[float, float, float] = (70.0, 72.0, 75.0)
    dot_bgr: tuple[float, float, float] = (40.0, 40.0, 200.0)
    body_bgr: tuple[float, float, float] = (35.0, 40.0, 45.0)
    gap_m: float = 0.004
    frame_m: float = 0.012
    dot_radius_m: float = 0.01

    def __post_init__(self) -> None:
        from .config import _check_int, _check_range
        _check_int('width', self.width, 16, 20000)
        _check_int('height', self.height, 16, 20000)
        _check_range('focal_px', self.focal_px, 1.0, 1e6)
        _check_range('camera_height_m', self.camera_height_m, 0.1, 100.0)
        _check_range('target_x', self.target_x, -100.0, 100.0)
        _check_range('target_y', self.target_y, -100.0, 100.0)
        _check_range('tilt_deg', self.tilt_deg, 0.0, 60.0)
        _check_range('tilt_azimuth_deg', self.tilt_azimuth_deg, -360.0, 360.0)
        _check_range('roll_deg', self.roll_deg, -180.0, 180.0)
        d = tuple(float(v) for v in self.dist_coeffs)
        if len(d) != 5 or not all(math.isfinite(v) for v in d):
            raise ValueError(f'dist_coeffs={self.dist_coeffs!r} is not allowed: must be 5 finite '
                             'values (k1, k2, p1, p2, k3)')
        object.__setattr__(self, 'dist_coeffs', d)
        _check_range('blur_sigma_px', self.blur_sigma_px, 0.0, 50.0)
        _check_range('noise_sigma', self.noise_sigma, 0.0, 100.0)
        _check_range('vignette', self.vignette, 0.0, 0.9)
        _check_range('light_gradient', self.light_gradient, 0.0, 0.9)
        if self.noise_mode not in NOISE_MODES:
            raise ValueError(f'noise_mode={self.noise_mode!r} is not allowed: must be one of '
                             f'{NOISE_MODES}')
        _check_int('supersample', self.supersample, 1, 16)
        _check_range('floor_px_per_m', self.floor_px_per_m, 50.0, 10000.0)
        for name in ('body_length_m', 'body_width_m', 'plate_m', 'gap_m', 'frame_m',
                     'dot_radius_m'):
            _check_range(name, getattr(self, name), 0.0, 1.0)
        _check_range('corner_plate_ratio', self.corner_plate_ratio, 1.0, 3.0)
        for name in ('tile_bgr', 'gap_bgr', 'surround_bgr', 'dot_bgr', 'body_bgr'):
            object.__setattr__(self, name, _bgr(name, getattr(self, name)))


def _camera_pose(s: RenderSettings) -> tuple[np.ndarray, np.ndarray]:
    """Rotation (world -> camera) and translation of the camera described by ``s``."""
    tilt, az, roll = (math.radians(v) for v in (s.tilt_deg, s.tilt_azimuth_deg, s.roll_deg))
    d = np.array([math.sin(tilt) * math.cos(az), math.sin(tilt) * math.sin(az), -math.cos(tilt)])
    target = np.array([s.target_x, s.target_y, 0.0])
    centre = target - d * (s.camera_height_m / math.cos(tilt))
    down = np.array([0.0, -1.0, 0.0])           # image rows grow towards arena -y
    y_c = down - (down @ d) * d
    y_c /= np.linalg.norm(y_c)
    x_c = np.cross(y_c, d)
    c, sn = math.cos(roll), math.sin(roll)
    x_r = c * x_c + sn * y_c
    y_r = -sn * x_c + c * y_c
    rot = np.stack([x_r, y_r, d])
    return rot, -rot @ centre


class SyntheticCamera:
    """An overhead camera over the arena of ``config`` (the same config the tracker reads).

    Args:
        config: arena, corner markers and robot markers (sizes, ids, height).
        settings: camera and image settings.
        pattern: optional (tiles, tiles) bool array indexed [row, col] (row 0 at the largest y,
            the world.txt convention); vibrating tiles get a red dot.
    """

    def __init__(self, config: TrackerConfig, settings: RenderSettings | None = None,
                 pattern: np.ndarray | None = None):
        self.config = config
        self.settings = s = settings or RenderSettings()
        if s.plate_m < config.robot_markers.size_m:
            raise ValueError(f'plate_m={s.plate_m} is out of range: must be >= the robot marker '
                             f'size {config.robot_markers.size_m} m')
        self.camera_matrix = np.array([[s.focal_px, 0.0, (s.width - 1) / 2.0],
                                       [0.0, s.focal_px, (s.height - 1) / 2.0],
                                       [0.0, 0.0, 1.0]])
        self.rotation, self.translation = _camera_pose(s)
        self._dict = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, config.dictionary))
        self._bits = self._dict.markerSize + 2
        self._floor = self._make_floor(pattern)
        self._gain = self._make_gain()
        self._maps = self._make_distortion_maps()
        self._textures: dict[tuple[int, float], tuple[np.ndarray, np.ndarray]] = {}
        self._body = np.ones((8, 8), np.float32)
        tex, tex_to_arena = self._floor
        h = self.image_from_plane(0.0) @ tex_to_arena
        border = s.surround_bgr if s.color else float(np.mean(s.surround_bgr))
        self._floor_img = cv2.warpPerspective(tex, h, (s.width, s.height), flags=cv2.INTER_LINEAR,
                                              borderMode=cv2.BORDER_CONSTANT, borderValue=border)
        self._buf = np.empty_like(self._floor_img)
        self._pool: np.ndarray | None = None

    # ---------------------------------------------------------------------------- geometry
    @property
    def calibration(self) -> CameraCalibration:
        """The exact intrinsics and distortion of this camera (for the tracker)."""
        s = self.settings
        return CameraCalibration(self.camera_matrix, np.array(s.dist_coeffs), (s.width, s.height))

    def image_from_plane(self, z: float) -> np.ndarray:
        """Homography arena (x, y) on the plane at height ``z`` -> ideal (undistorted) px."""
        r, t = self.rotation, self.translation
        h = self.camera_matrix @ np.column_stack([r[:, 0], r[:, 1], r[:, 2] * z + t])
        return h / h[2, 2]

    def project(self, points_xyz: np.ndarray) -> np.ndarray:
        """Arena points (..., 3) -> image px, distortion included."""
        p = np.asarray(points_xyz, dtype=np.float64)
        img, _ = cv2.projectPoints(p.reshape(-1, 1, 3), cv2.Rodrigues(self.rotation)[0],
                                   self.translation, self.camera_matrix,
                                   np.array(self.settings.dist_coeffs))
        return img.reshape(p.shape[:-1] + (2,))

    # ---------------------------------------------------------------------------- static parts
    def _make_floor(self, pattern: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        s, arena = self.settings, self.config.arena
        corner = self.config.corner_markers
        reach = max([0.0] + [max(abs(m.x - arena.size_m / 2), abs(m.y - arena.size_m / 2))
                             for m in corner.markers]) + corner.size_m
        half = max(arena.size_m / 2 + 0.05, reach + 0.05)
        lo = arena.size_m / 2 - half
        n = int(math.ceil(2 * half * s.floor_px_per_m))
        ppm = n / (2 * half)
        tex = np.empty((n, n, 3), np.float32)
        tex[:] = s.surround_bgr

        def px(v: float) -> int:
            return int(round((v - lo) * ppm))

        def rect(x0: float, y0: float, x1: float, y1: float, bgr: Sequence[float]) -> None:
            # arena rectangle -> texture rows (row 0 at the largest y)
            c0, c1 = px(x0), px(x1)
            r0, r1 = n - px(y1), n - px(y0)
            tex[max(r0, 0):max(r1, 0), max(c0, 0):max(c1, 0)] = bgr

        size, tile = arena.size_m, arena.tile_m
        rect(-s.frame_m, -s.frame_m, size + s.frame_m, size + s.frame_m, s.gap_bgr)
        pat = None if pattern is None else np.asarray(pattern, dtype=bool)
        if pat is not None and pat.shape != (arena.tiles_per_side, arena.tiles_per_side):
            raise ValueError(f'pattern has shape {pat.shape}: must be '
                             f'({arena.tiles_per_side}, {arena.tiles_per_side})')
        g = s.gap_m / 2
        for row in range(arena.tiles_per_side):
            for col in range(arena.tiles_per_side):
                x0 = col * tile
                y0 = (arena.tiles_per_side - 1 - row) * tile
                shade = 1.0 - 0.02 * ((row * 7 + col * 3) % 5) / 4
                rect(x0 + g, y0 + g, x0 + tile - g, y0 + tile - g,
                     [c * shade for c in s.tile_bgr])
                if pat is not None and pat[row, col]:
                    cx, cy = px(x0 + tile / 2), n - px(y0 + tile / 2)
                    cv2.circle(tex, (cx, cy), int(round(s.dot_radius_m * ppm)), s.dot_bgr, -1,
                               lineType=cv2.LINE_AA)
        # texture px (u, v) centre -> arena metres
        tex_to_arena = np.array([[1 / ppm, 0.0, lo + 0.5 / ppm],
                                 [0.0, -1 / ppm, lo + 2 * half - 0.5 / ppm],
                                 [0.0, 0.0, 1.0]])
        if not s.color:
            tex = cv2.cvtColor(tex, cv2.COLOR_BGR2GRAY)
        return tex, tex_to_arena

    def _make_gain(self) -> np.ndarray:
        s = self.settings
        yy, xx = np.mgrid[0:s.height, 0:s.width].astype(np.float32)
        cx, cy = (s.width - 1) / 2, (s.height - 1) / 2
        r2 = ((xx - cx) ** 2 + (yy - cy) ** 2) / (cx ** 2 + cy ** 2)
        gain = (1.0 - s.vignette * r2) * (1.0 + s.light_gradient * ((xx - cx) / s.width
                                                                    + 0.3 * (yy - cy) / s.height))
        gain = gain.astype(np.float32)
        return np.repeat(gain[..., None], 3, axis=2) if s.color else gain

    def _make_distortion_maps(self) -> tuple[np.ndarray, np.ndarray] | None:
        s = self.settings
        if not any(s.dist_coeffs):
            return None
        yy, xx = np.mgrid[0:s.height, 0:s.width].astype(np.float64)
        pts = np.stack([xx.ravel(), yy.ravel()], axis=1).reshape(-1, 1, 2)
        crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 30, 1e-7)
        und = cv2.undistortPoints(pts, self.camera_matrix, np.array(s.dist_coeffs), R=None,
                                  P=self.camera_matrix, criteria=crit).reshape(s.height, s.width,
                                                                               2)
        return und[..., 0].astype(np.float32), und[..., 1].astype(np.float32)

    def _marker_texture(self, marker_id: int, plate_ratio: float) -> tuple[np.ndarray, np.ndarray]:
        """(texture, alpha) of a marker on a white plate ``plate_ratio`` times its size."""
        key = (marker_id, plate_ratio)
        if key not in self._textures:
            cell = 16
            side = self._bits * cell
            img = cv2.aruco.generateImageMarker(self._dict, int(marker_id), side, borderBits=1)
            plate = int(round(side * plate_ratio))
            plate += (plate - side) % 2
            tex = np.full((plate, plate), 255.0, np.float32)
            o = (plate - side) // 2
            tex[o:o + side, o:o + side] = img
            if self.settings.color:
                tex = np.repeat(tex[..., None], 3, axis=2)
            self._textures[key] = (tex, np.ones(tex.shape[:2], np.float32))
        return self._textures[key]

    # ---------------------------------------------------------------------------- drawing
    def _draw(self, img: np.ndarray, tex: np.ndarray, alpha: np.ndarray,
              tex_to_arena: np.ndarray, z: float) -> None:
        """Composite texture ``tex`` (premultiplied by ``alpha``) on the plane at height ``z``."""
        s = self.settings
        h_img = self.image_from_plane(z) @ tex_to_arena
        th, tw = alpha.shape
        box = np.array([[-0.5, -0.5], [tw - 0.5, -0.5], [tw - 0.5, th - 0.5], [-0.5, th - 0.5]])
        q = box @ h_img[:, :2].T + h_img[:, 2]
        q = q[:, :2] / q[:, 2:3]
        x0 = max(int(math.floor(q[:, 0].min())) - 2, 0)
        y0 = max(int(math.floor(q[:, 1].min())) - 2, 0)
        x1 = min(int(math.ceil(q[:, 0].max())) + 3, s.width)
        y1 = min(int(math.ceil(q[:, 1].max())) + 3, s.height)
        if x1 <= x0 or y1 <= y0:
            return
        k = s.supersample
        # image px -> supersampled window px: u' = k (u - x0) + (k - 1) / 2
        to_hi = np.array([[k, 0.0, (k - 1) / 2 - k * x0], [0.0, k, (k - 1) / 2 - k * y0],
                          [0.0, 0.0, 1.0]])
        m = to_hi @ h_img
        size = (k * (x1 - x0), k * (y1 - y0))
        flags = cv2.INTER_LINEAR
        hi = cv2.warpPerspective(tex, m, size, flags=flags, borderMode=cv2.BORDER_CONSTANT,
                                 borderValue=0)
        a_hi = cv2.warpPerspective(alpha, m, size, flags=flags, borderMode=cv2.BORDER_CONSTANT,
                                   borderValue=0)
        lo = cv2.resize(hi, (x1 - x0, y1 - y0), interpolation=cv2.INTER_AREA)
        a = cv2.resize(a_hi, (x1 - x0, y1 - y0), interpolation=cv2.INTER_AREA)
        roi = img[y0:y1, x0:x1]
        if roi.ndim == 3:
            a = a[..., None]
            if lo.ndim == 2:
                lo = lo[..., None]
        roi *= 1.0 - a
        roi += lo

    def _square_to_arena(self, x: float, y: float, yaw: float, side_m: float,
                         n_px: int, length_m: float | None = None) -> np.ndarray:
        """Texture px of an ``n_px`` texture -> arena, for a rectangle centred at (x, y)."""
        length_m = side_m if length_m is None else length_m
        theta = yaw - math.pi / 2                     # texture up = +y of the marker frame
        c, sn = math.cos(theta), math.sin(theta)
        sx, sy = side_m / n_px, length_m / n_px
        # texture (u, v) -> marker frame (mx, my): mx = (u + 0.5) sx - side/2, my = length/2 - ..
        local = np.array([[sx, 0.0, 0.5 * sx - side_m / 2],
                          [0.0, -sy, length_m / 2 - 0.5 * sy],
                          [0.0, 0.0, 1.0]])
        pose = np.array([[c, -sn, x], [sn, c, y], [0.0, 0.0, 1.0]])
        return pose @ local

    def render(self, poses: np.ndarray | Sequence[Sequence[float]], rng: np.random.Generator,
               robots: Sequence[int] | None = None) -> np.ndarray:
        """Render one frame.

        Args:
            poses: (n, 3) robot poses (x, y, yaw) in arena metres / rad (yaw from +x to +y).
            rng: source of the sensor noise.
            robots: robot numbers of the rows of ``poses`` (their markers come from
                ``config.robot_markers.ids``); default: the first n robots of the config.

        Returns:
            (height, width, 3) BGR uint8 frame (or (height, width) grey when not ``color``),
            a new array. Not thread-safe: one camera object reuses a drawing buffer.
        """
        s, cfg = self.settings, self.config
        poses = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
        numbers = list(cfg.robot_numbers[:len(poses)]) if robots is None else list(robots)
        if len(numbers) != len(poses):
            raise ValueError(f'robots has {len(numbers)} entries for {len(poses)} poses')
        marker_of = dict(cfg.robot_markers.ids)
        for r in numbers:
            if r not in marker_of:
                raise ValueError(f'robot {r} has no marker in config.robot_markers.ids')
        img = self._buf
        np.copyto(img, self._floor_img)
        corner = cfg.corner_markers
        for m in corner.markers:
            tex, alpha = self._marker_texture(m.id, s.corner_plate_ratio)
            size = corner.size_m * tex.shape[0] / (self._bits * 16)
            t2a = self._square_to_arena(m.x, m.y, math.radians(m.yaw_deg), size, tex.shape[0])
            self._draw(img, tex, alpha, t2a, 0.0)
        rm = cfg.robot_markers
        offset = math.radians(rm.yaw_offset_deg)
        body_color = s.body_bgr if s.color else float(np.mean(s.body_bgr))
        body_tex = (np.ones((8, 8, 3), np.float32) * np.float32(body_color) if s.color
                    else np.full((8, 8), body_color, np.float32))
        for (x, y, yaw), r in zip(poses, numbers):
            heading = yaw - offset
            t2a = self._square_to_arena(x, y, heading, s.body_width_m, 8, s.body_length_m)
            for frac in (0.0, 0.33, 0.66, 0.97):
                self._draw(img, body_tex, self._body, t2a, frac * rm.height_m)
            tex, alpha = self._marker_texture(marker_of[r], s.plate_m / rm.size_m)
            size = rm.size_m * tex.shape[0] / (self._bits * 16)
            t2a = self._square_to_arena(x, y, heading, size, tex.shape[0])
            self._draw(img, tex, alpha, t2a, rm.height_m)
        out = cv2.multiply(img, self._gain, dtype=cv2.CV_8U)
        if s.blur_sigma_px > 0:
            out = cv2.GaussianBlur(out, (0, 0), s.blur_sigma_px)
        if self._maps is not None:
            out = cv2.remap(out, self._maps[0], self._maps[1], cv2.INTER_LINEAR,
                            borderMode=cv2.BORDER_REPLICATE)
        if s.noise_sigma > 0:
            noise, sign = self._noise(rng)
            out = cv2.addWeighted(out, 1.0, noise, sign, 0.0, dtype=cv2.CV_8U)
        return out

    def _noise(self, rng: np.random.Generator) -> tuple[np.ndarray, float]:
        """Sensor noise of one frame (float32, grey levels) and the sign to add it with."""
        s = self.settings
        shape = (s.height, s.width, 3) if s.color else (s.height, s.width)
        sigma = np.float32(s.noise_sigma)
        if s.noise_mode == 'fresh':
            return rng.standard_normal(shape, dtype=np.float32) * sigma, 1.0
        if self._pool is None:
            big = (shape[0] + _POOL_PAD, shape[1] + _POOL_PAD) + shape[2:]
            self._pool = rng.standard_normal(big, dtype=np.float32) * sigma
        dy, dx = (int(v) for v in rng.integers(0, _POOL_PAD, size=2))
        view = self._pool[dy:dy + shape[0], dx:dx + shape[1]]
        return view, (1.0 if rng.random() < 0.5 else -1.0)

    def marker_image_corners(self, poses: np.ndarray) -> np.ndarray:
        """Exact image corners (n, 4, 2) of the robot markers at ``poses`` (with distortion)."""
        rm = self.config.robot_markers
        poses = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
        c = marker_corners(poses[:, 0], poses[:, 1],
                           poses[:, 2] - math.radians(rm.yaw_offset_deg), rm.size_m)
        xyz = np.concatenate([c, np.full(c.shape[:-1] + (1,), rm.height_m)], axis=-1)
        return self.project(xyz)


def random_poses(n: int, rng: np.random.Generator, size_m: float = 1.0, margin_m: float = 0.03,
                 min_separation_m: float = 0.05, max_tries: int = 10000) -> np.ndarray:
    """``n`` random robot poses (x, y, yaw) inside the arena, at least ``min_separation_m`` apart.

    Raises:
        ValueError: when the robots do not fit within ``max_tries`` draws.
    """
    out: list[np.ndarray] = []
    tries = 0
    while len(out) < n:
        tries += 1
        if tries > max_tries:
            raise ValueError(f'n={n} robots do not fit {min_separation_m} m apart')
        p = np.array([rng.uniform(margin_m, size_m - margin_m),
                      rng.uniform(margin_m, size_m - margin_m), rng.uniform(-math.pi, math.pi)])
        if all(math.hypot(p[0] - q[0], p[1] - q[1]) >= min_separation_m for q in out):
            out.append(p)
    return np.array(out).reshape(n, 3)


def move_poses(poses: np.ndarray, dt: float, speed_mps: float, rng: np.random.Generator,
               turn_sigma_rad: float = 0.2, size_m: float = 1.0, margin_m: float = 0.03,
               min_separation_m: float = 0.05) -> np.ndarray:
    """Drive each robot ``speed_mps * dt`` along its heading, with a random heading change.

    A test and benchmark helper for frame sequences (not the simulator's kinematics): the
    heading turns by N(0, turn_sigma_rad) each step; a robot that would leave the arena or come
    closer than ``min_separation_m`` to another stays put and turns around instead.
    """
    p = np.array(poses, dtype=np.float64).reshape(-1, 3)
    p[:, 2] += rng.normal(0.0, turn_sigma_rad, len(p))
    step = speed_mps * dt
    for i in range(len(p)):
        nx = p[i, 0] + step * math.cos(p[i, 2])
        ny = p[i, 1] + step * math.sin(p[i, 2])
        others = np.delete(p[:, :2], i, axis=0)
        near = False
        if others.size:
            d_new = np.min(np.hypot(others[:, 0] - nx, others[:, 1] - ny))
            d_now = np.min(np.hypot(others[:, 0] - p[i, 0], others[:, 1] - p[i, 1]))
            near = d_new < min_separation_m and d_new < d_now
        lo, hi = margin_m, size_m - margin_m
        if near or not (lo <= nx <= hi and lo <= ny <= hi):
            p[i, 2] += math.pi
        else:
            p[i, 0], p[i, 1] = nx, ny
    p[:, 2] = (p[:, 2] + math.pi) % (2 * math.pi) - math.pi
    return p
