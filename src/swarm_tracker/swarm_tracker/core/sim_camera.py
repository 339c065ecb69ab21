"""A simulator's overhead camera: the synthetic camera on a sim-time schedule.

``sim_node`` (swarm_sim) steps its world and, after each step, asks ``SimCamera.due(t)``; when a
frame is due it renders the robots at their poses of that step (``SimCamera.frame(t, poses)``)
and publishes the encoded buffer as sensor_msgs/Image, with ``camera_info()`` as
sensor_msgs/CameraInfo. Everything here is ROS-free: the node only copies fields.

Schedule: the first frame is due at the first step (t >= 0), then whenever ``t`` has advanced by
``period_s`` since the last frame (the rule ``LiveSim`` uses for its ground-truth poses), so
with ``period_s`` a multiple of the pose period and both started at the same step, every frame
time is also a ground-truth time.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .calibration import camera_info_fields, CameraCalibration, CameraInfoFields
from .config import _check_range, TrackerConfig
from .image import encode_image
from .render import RenderSettings, SyntheticCamera

_EPS = 1e-9    # s: slack on the schedule against the rounding of accumulated sim time


@dataclass(frozen=True, eq=False)
class CameraFrame:
    """One encoded frame: the fields of a sensor_msgs/Image, and its time ``t`` (s)."""

    t: float
    encoding: str
    height: int
    width: int
    step: int
    data: bytes


class SimCamera:
    """``SyntheticCamera`` frames of a simulated trial, every ``period_s`` of sim time.

    Args:
        config: the tracker config (arena, corner and robot markers) the frames show.
        settings: camera and image settings (``noise_mode='pooled'``, ``color=False`` keep a
            1080p frame near 12 ms to render and 2 MB to send).
        period_s: sim seconds between frames, in (0, 3600].
        rng: the source of the sensor noise (kept and advanced).
        robots: robot numbers of the rows of the poses handed to ``frame``; each must have a
            marker in ``config.robot_markers.ids``.
        pattern: optional (tiles, tiles) bool array [row, col] (row 0 at the largest y): red
            dots on the vibrating tiles.

    Raises:
        ValueError: for a bad period, or a robot without a marker in the config.
    """

    def __init__(self, config: TrackerConfig, settings: RenderSettings, period_s: float,
                 rng: np.random.Generator, robots: Sequence[int],
                 pattern: np.ndarray | None = None):
        _check_range('period_s', period_s, 0.0, 3600.0, lo_open=True)
        markers = dict(config.robot_markers.ids)
        missing = [int(r) for r in robots if int(r) not in markers]
        if missing:
            raise ValueError(f'robots {missing} have no marker in the tracker config '
                             f'(robot_markers.ids covers robots {sorted(markers)}): give a '
                             'config file with a marker for every robot')
        self.period_s = float(period_s)
        self.robots = tuple(int(r) for r in robots)
        self.camera = SyntheticCamera(config, settings, pattern)
        self._rng = rng
        self._next = 0.0
        self.frames = 0

    @property
    def calibration(self) -> CameraCalibration:
        """The exact intrinsics and distortion of the camera."""
        return self.camera.calibration

    def camera_info(self) -> CameraInfoFields:
        """The CameraInfo fields of the camera."""
        return camera_info_fields(self.calibration)

    def due(self, t: float) -> bool:
        """Whether a frame is due at sim time ``t`` (s); if so, the next one is scheduled."""
        if t + _EPS < self._next:
            return False
        self._next = t + self.period_s
        return True

    def frame(self, t: float, poses: np.ndarray) -> CameraFrame:
        """Render and encode the frame at time ``t`` of robots at ``poses`` (n, 3: x, y, yaw)."""
        img = self.camera.render(poses, self._rng, robots=self.robots)
        self.frames += 1
        return CameraFrame(float(t), *encode_image(img))
