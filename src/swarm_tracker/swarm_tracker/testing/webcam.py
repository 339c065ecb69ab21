"""A webcam-like overhead view of the arena, for tests and benchmarks of the tracker.

Written independently of ``swarm_tracker.core.render`` (the simulator's camera), so that the
tracker is not judged only on frames made by the code its authors tuned it on. It works the
other way round: instead of warping marker textures into the image, it casts a ray through
every (sub-)pixel of a distorted pinhole camera and looks up what the ray hits.

Physics, in this order:

1. Scene radiance in linear light: paper reflectance ``paper`` (tiles, marker plates), ink
   ``ink`` (marker cells), darker tile gaps, a dark surround and dark robot bodies; uneven
   light (vignetting). Markers and their surroundings are integrated over ``supersample`` x
   ``supersample`` rays per pixel, so edges carry their exact pixel coverage.
2. Motion blur: a moving robot is rendered at ``motion_steps`` poses spread over the exposure
   (``exposure_s``, along the velocity handed in) and averaged; the ground truth is the pose
   at mid-exposure.
3. Lens blur: a Gaussian of ``lens_blur_px`` (sigma) in linear light.
4. Sensor noise in linear light: shot noise (variance ``shot_noise**2 * signal``) plus read
   noise ``read_noise``, drawn from the Generator handed in.
5. The camera's tone curve (a power law 1 / ``gamma`` with an S-shaped contrast boost
   ``contrast``), 8-bit quantisation, and JPEG compression at ``jpeg_quality`` (0 = none).

Camera: ``width`` x ``height`` px, focal ``focal_px``, principal point ``principal`` (px,
None = the image centre), OpenCV distortion ``dist_coeffs`` (k1, k2, p1, p2, k3), placed
``camera_height_m`` above the arena point ``target``, looking down, then tilted ``tilt_deg``
about an axis at ``tilt_axis_deg`` in the floor plane and rotated ``roll_deg`` about the view.
``camera_info()`` returns its true K and D, as a calibrated camera's CameraInfo would.

Frames are grey uint8 (a webcam's luma). Pure: a frame depends only on its arguments and the
Generator.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import cv2
import numpy as np

from swarm_tracker.core.config import _check_int, _check_range, TrackerConfig


@dataclass(frozen=True)
class WebcamSettings:
    """Camera, scene and image-chain settings (see the module docstring)."""

    width: int = 1920
    height: int = 1080
    focal_px: float = 1400.0
    principal: tuple[float, float] | None = None
    dist_coeffs: tuple[float, float, float, float, float] = (-0.12, 0.04, 3e-4, -2e-4, 0.0)
    camera_height_m: float = 1.65
    target: tuple[float, float] = (0.5, 0.5)
    tilt_deg: float = 4.0
    tilt_axis_deg: float = 30.0
    roll_deg: float = -2.0
    paper: float = 0.80
    ink: float = 0.05
    gap: float = 0.35
    surround: float = 0.08
    body: float = 0.06
    plate_m: float = 0.033
    body_m: tuple[float, float] = (0.033, 0.025)
    exposure: float = 1.0
    vignette: float = 0.3
    supersample: int = 4
    motion_steps: int = 7
    exposure_s: float = 1.0 / 30.0
    lens_blur_px: float = 0.7
    shot_noise: float = 0.02
    read_noise: float = 0.004
    gamma: float = 2.2
    contrast: float = 0.15
    jpeg_quality: int = 85

    def __post_init__(self) -> None:
        for name, lo, hi in (('width', 16, 20000), ('height', 16, 20000),
                             ('supersample', 1, 16), ('motion_steps', 1, 100),
                             ('jpeg_quality', 0, 100)):
            _check_int(name, getattr(self, name), lo, hi)
        for name, lo, hi in (('focal_px', 1.0, 1e6), ('camera_height_m', 0.1, 100.0),
                             ('tilt_deg', 0.0, 45.0), ('paper', 0.0, 1.0), ('ink', 0.0, 1.0),
                             ('exposure', 0.0, 10.0), ('vignette', 0.0, 0.9),
                             ('exposure_s', 0.0, 10.0), ('lens_blur_px', 0.0, 20.0),
                             ('shot_noise', 0.0, 1.0), ('read_noise', 0.0, 1.0),
                             ('gamma', 0.5, 5.0), ('contrast', 0.0, 0.5)):
            _check_range(name, getattr(self, name), lo, hi)
        if len(self.dist_coeffs) != 5:
            raise ValueError(f'dist_coeffs={self.dist_coeffs!r} is not allowed: must be 5 values')


def tone_curve(linear: np.ndarray, gamma: float, contrast: float) -> np.ndarray:
    """Linear light in [0, 1] -> encoded value in [0, 1]: power 1/gamma, then an S-curve."""
    v = np.power(np.clip(linear, 0.0, 1.0), 1.0 / gamma)
    return np.clip(v + contrast * v * (1.0 - v) * (2.0 * v - 1.0) * 2.0, 0.0, 1.0)


def _rot(axis: np.ndarray, angle: float) -> np.ndarray:
    return cv2.Rodrigues(np.asarray(axis, float).reshape(3, 1) * angle)[0]


class WebcamRenderer:
    """Renders the arena of ``config`` (corner markers, robots with their markers).

    Args:
        config: the tracker config whose dictionary, corner and robot markers are drawn.
        settings: camera, scene and image chain.
    """

    def __init__(self, config: TrackerConfig, settings: WebcamSettings | None = None):
        self.config = config
        self.s = s = settings or WebcamSettings()
        cx, cy = s.principal if s.principal is not None else ((s.width - 1) / 2,
                                                               (s.height - 1) / 2)
        self.K = np.array([[s.focal_px, 0, cx], [0, s.focal_px, cy], [0, 0, 1.0]])
        self.D = np.array(s.dist_coeffs, float)
        # camera axes in world coordinates: x along +x, y along -y, z (view) down
        down = np.diag([1.0, -1.0, -1.0])
        a = math.radians(s.tilt_axis_deg)
        tilt = _rot([math.cos(a), math.sin(a), 0.0], math.radians(s.tilt_deg))
        cam_to_world = tilt @ down
        cam_to_world = cam_to_world @ _rot([0, 0, 1.0], math.radians(s.roll_deg))
        self.R = cam_to_world.T                       # world -> camera
        view = cam_to_world[:, 2]
        dist = s.camera_height_m / -view[2]
        self.C = np.array([s.target[0], s.target[1], 0.0]) - dist * view
        d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, config.dictionary))
        self._cells = d.markerSize + 2
        self._bits = {}
        ids = [m.id for m in config.corner_markers.markers] + [m for _, m in
                                                               config.robot_markers.ids]
        for mid in ids:
            img = cv2.aruco.generateImageMarker(d, int(mid), self._cells, borderBits=1)
            self._bits[mid] = (img > 127)
        self._base = self._render_base()

    # ------------------------------------------------------------------ geometry
    def camera_info(self) -> tuple[np.ndarray, np.ndarray, tuple[int, int]]:
        """(K 3x3, D (5,), (width, height)): the camera's true calibration."""
        return self.K.copy(), self.D.copy(), (self.s.width, self.s.height)

    def project(self, xyz: np.ndarray) -> np.ndarray:
        """Arena points (n, 3) -> image px (n, 2), distortion included."""
        p = np.asarray(xyz, float).reshape(-1, 1, 3)
        img, _ = cv2.projectPoints(p, cv2.Rodrigues(self.R)[0], -self.R @ self.C, self.K,
                                   self.D)
        return img.reshape(-1, 2)

    def _rays(self, px: np.ndarray) -> np.ndarray:
        """Image points (n, 2) -> world ray directions (n, 3)."""
        crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-9)
        n = cv2.undistortPoints(px.reshape(-1, 1, 2).astype(np.float64), self.K, self.D,
                                criteria=crit).reshape(-1, 2)
        r = self.R
        return np.stack([r[0, j] * n[:, 0] + r[1, j] * n[:, 1] + r[2, j] for j in range(3)],
                        axis=1)                       # rows: R^T @ (x, y, 1)

    def _hit(self, rays: np.ndarray, z: float) -> np.ndarray:
        t = (z - self.C[2]) / rays[:, 2]
        return np.stack([self.C[0] + t * rays[:, 0], self.C[1] + t * rays[:, 1]], axis=1)

    # ------------------------------------------------------------------ scene
    def _marker_value(self, mid: int, local: np.ndarray, size: float, plate: float,
                      base: np.ndarray) -> np.ndarray:
        """Reflectance at marker-frame points (n, 2) (x right, y to the top edge)."""
        out = base.copy()
        on_plate = (np.abs(local[:, 0]) < plate / 2) & (np.abs(local[:, 1]) < plate / 2)
        out[on_plate] = self.s.paper
        cell = size / self._cells
        col = np.floor((local[:, 0] + size / 2) / cell).astype(int)
        row = np.floor((size / 2 - local[:, 1]) / cell).astype(int)
        inside = (col >= 0) & (col < self._cells) & (row >= 0) & (row < self._cells)
        bits = self._bits[mid]
        white = bits[row[inside], col[inside]]
        out[inside] = np.where(white, self.s.paper, self.s.ink)
        return out

    @staticmethod
    def _local(xy: np.ndarray, x: float, y: float, yaw: float) -> np.ndarray:
        theta = yaw - math.pi / 2
        c, s = math.cos(theta), math.sin(theta)
        dx, dy = xy[:, 0] - x, xy[:, 1] - y
        return np.stack([c * dx + s * dy, -s * dx + c * dy], axis=1)

    def _floor(self, xy: np.ndarray) -> np.ndarray:
        s, arena = self.s, self.config.arena
        val = np.full(len(xy), s.surround)
        size, tile = arena.size_m, arena.tile_m
        on = (xy[:, 0] > -0.012) & (xy[:, 0] < size + 0.012) & (xy[:, 1] > -0.012) & (
            xy[:, 1] < size + 0.012)
        val[on] = s.gap
        fx, fy = np.mod(xy[:, 0], tile), np.mod(xy[:, 1], tile)
        in_tile = on & (xy[:, 0] > 0) & (xy[:, 0] < size) & (xy[:, 1] > 0) & (xy[:, 1] < size)
        in_tile &= (fx > 0.002) & (fx < tile - 0.002) & (fy > 0.002) & (fy < tile - 0.002)
        val[in_tile] = s.paper * 0.95
        cm = self.config.corner_markers
        for m in cm.markers:
            loc = self._local(xy, m.x, m.y, math.radians(m.yaw_deg))
            near = (np.abs(loc[:, 0]) < cm.size_m) & (np.abs(loc[:, 1]) < cm.size_m)
            if near.any():
                val[near] = self._marker_value(m.id, loc[near], cm.size_m, cm.size_m * 1.5,
                                               val[near])
        return val

    def _planes(self, rays: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Where the rays meet the floor, the body's mid-height and the marker plane."""
        h = self.config.robot_markers.height_m
        return self._hit(rays, 0.0), self._hit(rays, h / 2), self._hit(rays, h)

    def _robots(self, planes, floor: np.ndarray, poses) -> np.ndarray:
        """Radiance of rays (given by their ``planes`` hits) that may hit robots, else ``floor``.

        ``poses``: (robot, (x, y, yaw)) pairs. A robot is a dark box (its footprint on the floor
        and at mid-height stand for its sides) carrying a white plate with its marker on top.
        """
        s, rm = self.s, self.config.robot_markers
        val = floor.copy()
        ground, mid, top = planes
        ids = dict(rm.ids)
        half = np.array(s.body_m) / 2
        for robot, (x, y, yaw) in poses:
            for xy in (ground, mid):
                loc = self._local(xy, x, y, yaw)
                val[(np.abs(loc[:, 0]) < half[1]) & (np.abs(loc[:, 1]) < half[0])] = s.body
            loc = self._local(top, x, y, yaw)
            near = (np.abs(loc[:, 0]) < s.plate_m / 2) & (np.abs(loc[:, 1]) < s.plate_m / 2)
            if near.any():
                val[near] = self._marker_value(ids[robot], loc[near], rm.size_m, s.plate_m,
                                               val[near])
        return val

    def _gain(self, px: np.ndarray) -> np.ndarray:
        s = self.s
        r2 = (((px[:, 0] - self.K[0, 2]) / s.width) ** 2
              + ((px[:, 1] - self.K[1, 2]) / s.height) ** 2) * 2.0
        return s.exposure * (1.0 - s.vignette * r2)

    def _render_base(self) -> np.ndarray:
        """The static floor (linear light), corner markers supersampled.

        Outside the supersampled windows the floor point of each pixel is interpolated from
        rays cast every 8 px (the mapping is smooth; only markers need sub-pixel exactness).
        """
        s = self.s
        step = 8
        gy, gx = np.mgrid[0:s.height + step:step, 0:s.width + step:step]
        coarse = self._hit(self._rays(np.column_stack([gx.ravel(), gy.ravel()]).astype(
            np.float64)), 0.0).reshape(gy.shape + (2,))
        yy, xx = np.mgrid[0:s.height, 0:s.width]
        fx, fy = (xx / step).astype(np.float32), (yy / step).astype(np.float32)
        xy = np.stack([cv2.remap(coarse[..., k].astype(np.float32), fx, fy, cv2.INTER_LINEAR)
                       for k in range(2)], axis=-1).reshape(-1, 2).astype(np.float64)
        px = np.column_stack([xx.ravel(), yy.ravel()]).astype(np.float64)
        img = (self._floor(xy) * self._gain(px)).reshape(s.height, s.width)
        cm = self.config.corner_markers
        for m in cm.markers:
            pts = [[m.x + dx, m.y + dy, 0.0] for dx in (-cm.size_m, cm.size_m)
                   for dy in (-cm.size_m, cm.size_m)]
            self._supersample(img, self.project(np.array(pts)), lambda planes, f: f)
        return img.astype(np.float32)

    def _supersample(self, img: np.ndarray, extent_px: np.ndarray, fn) -> None:
        """Replace the window around ``extent_px`` by the mean of ``fn(rays, floor)``."""
        s = self.s
        x0, y0 = np.floor(extent_px.min(axis=0)).astype(int) - 2
        x1, y1 = np.ceil(extent_px.max(axis=0)).astype(int) + 3
        x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, s.width), min(y1, s.height)
        if x1 <= x0 or y1 <= y0:
            return
        n = s.supersample
        off = (np.arange(n) + 0.5) / n - 0.5
        ys = (np.arange(y0, y1)[:, None] + off[None, :]).ravel()
        xs = (np.arange(x0, x1)[:, None] + off[None, :]).ravel()
        gx, gy = np.meshgrid(xs, ys)
        px = np.column_stack([gx.ravel(), gy.ravel()])
        planes = self._planes(self._rays(px))
        val = fn(planes, self._floor(planes[0])) * self._gain(px)
        h, w = y1 - y0, x1 - x0
        img[y0:y1, x0:x1] = val.reshape(h, n, w, n).mean(axis=(1, 3))

    # ------------------------------------------------------------------ frames
    def linear(self, poses: dict[int, tuple[float, float, float]],
               velocity: dict[int, tuple[float, float]] | None = None) -> np.ndarray:
        """The sharp linear-light frame (float32) with the robots at ``poses``.

        ``poses``: robot number -> (x, y, yaw) at mid-exposure; ``velocity``: robot number ->
        (vx, vy) m/s during the exposure (motion blur), default at rest.
        """
        s = self.s
        img = self._base.copy()
        velocity = velocity or {}
        rm = self.config.robot_markers
        for robot, (x, y, yaw) in poses.items():
            vx, vy = velocity.get(robot, (0.0, 0.0))
            k = s.motion_steps if (vx or vy) and s.exposure_s > 0 else 1
            frac = (np.arange(k) + 0.5) / k - 0.5 if k > 1 else np.zeros(1)
            subs = [(x + f * vx * s.exposure_s, y + f * vy * s.exposure_s, yaw) for f in frac]
            reach = 0.025
            pts = np.array([[px, py, z] for px, py, _ in subs for px in (px - reach, px + reach)
                            for py in (py - reach, py + reach) for z in (0.0, rm.height_m)])
            others = [(r, p) for r, p in poses.items() if r != robot and math.hypot(
                p[0] - x, p[1] - y) < 0.12]

            def fn(planes, floor, subs=subs, others=others, robot=robot):
                base = self._robots(planes, floor, others)
                acc = np.zeros(len(floor))
                for sp in subs:
                    acc += self._robots(planes, base, [(robot, sp)])
                return acc / len(subs)
            self._supersample(img, self.project(pts), fn)
        return img

    def finish(self, linear: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Lens blur, noise, tone curve, quantisation and JPEG: the frame as a webcam sends it."""
        s = self.s
        img = linear.astype(np.float32)
        if s.lens_blur_px > 0:
            img = cv2.GaussianBlur(img, (0, 0), s.lens_blur_px)
        if s.shot_noise > 0 or s.read_noise > 0:
            var = s.shot_noise ** 2 * np.clip(img, 0, None) + s.read_noise ** 2
            img = img + np.sqrt(var) * rng.standard_normal(img.shape, dtype=np.float32)
        out = np.round(tone_curve(img, s.gamma, s.contrast) * 255.0).astype(np.uint8)
        if s.jpeg_quality > 0:
            ok, buf = cv2.imencode('.jpg', out, [cv2.IMWRITE_JPEG_QUALITY, int(s.jpeg_quality)])
            out = cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE)
        return out

    def render(self, poses: dict[int, tuple[float, float, float]], rng: np.random.Generator,
               velocity: dict[int, tuple[float, float]] | None = None) -> np.ndarray:
        """One grey uint8 frame: ``linear(poses, velocity)`` through ``finish``."""
        return self.finish(self.linear(poses, velocity), rng)


def drive(renderer: WebcamRenderer, frames: int, fps: float, speed_mps: float,
          rng: np.random.Generator, robots: int | None = None,
          min_separation_m: float = 0.06) -> list[tuple[float, np.ndarray, np.ndarray]]:
    """A sequence of ``frames`` frames at ``fps``: the robots drive at ``speed_mps``.

    Returns (t, frame, truth) per frame, truth (k, 3) = (x, y, yaw) of the first ``robots``
    configured robots (all by default) at mid-exposure, in ascending robot number; each robot
    moves along its heading during the exposure (motion blur).
    """
    from swarm_tracker.core.render import move_poses, random_poses
    numbers = renderer.config.robot_numbers[:robots]
    poses = random_poses(len(numbers), rng, min_separation_m=min_separation_m)
    out = []
    for k in range(frames):
        pose = {r: tuple(p) for r, p in zip(numbers, poses)}
        vel = {r: (speed_mps * math.cos(p[2]), speed_mps * math.sin(p[2]))
               for r, p in zip(numbers, poses)}
        out.append((k / fps, renderer.render(pose, rng, vel), poses.copy()))
        poses = move_poses(poses, 1.0 / fps, speed_mps, rng, min_separation_m=min_separation_m)
    return out


def score(tracker_factory, sequences, wrong_mm: float = 50.0):
    """Run a tracker over frame sequences and compare with the truth.

    ``tracker_factory()`` makes a fresh ``ArenaTracker`` for each sequence (a list of ``drive``
    items). Returns (found, wrong, published, errors_mm, ms_per_frame): reads within
    ``wrong_mm`` of the truth, reads farther off (misread ids), fresh reported poses, the
    position errors of the found reads and the wall time of each ``process`` call.
    """
    import time
    found = wrong = published = 0
    err: list[float] = []
    ms: list[float] = []
    for seq in sequences:
        trk = tracker_factory()
        robots = trk.config.robot_numbers
        for t, frame, truth in seq:
            t0 = time.perf_counter()
            res = trk.process(frame, t)
            ms.append((time.perf_counter() - t0) * 1000)
            published += sum(p.detected for p in res.poses)
            for i, r in enumerate(robots[:len(truth)]):
                m = res.measurements.get(r)
                if m is None:
                    continue
                e = 1000.0 * math.hypot(m.x - truth[i, 0], m.y - truth[i, 1])
                if e > wrong_mm:
                    wrong += 1
                else:
                    found += 1
                    err.append(e)
    return found, wrong, published, err, ms
