"""One frame in, robot poses out: detection, undistortion, homography, pose, continuity.

``ArenaTracker.process(frame, t)`` is the whole tracker for one frame; ``camera_node`` and
``swarm-analysis track`` only feed it frames and times.

Search strategy (``config.detection``): a full-frame search on the first frame, every
``full_search_every`` frames, while no homography is known, and whenever no robot has a recent
enough pose to put a window around (after a gap in the frames); in between (``roi_tracking``)
only windows around each robot's last image position, grown by how far it may have driven since
(``max_speed_mps``). The camera is fixed, so the homography is refitted at each full search
(from the corner markers seen then) and kept in between. A robot that is lost from its window is
found again at the next full search.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math

import numpy as np

from .calibration import CameraCalibration, undistort_points
from .config import TrackerConfig
from .detection import Detections, MarkerDetector, to_gray
from .homography import ArenaHomography, fit_homography
from .pose import marker_poses
from .tracking import Measurement, PoseTracker, TrackedPose


@dataclass(frozen=True, eq=False)
class FrameResult:
    """What one processed frame gave.

    Attributes:
        t: the frame time (s).
        poses: reportable poses after continuity (ascending robot number).
        measurements: robot -> this frame's raw measurement (accepted or not).
        detections: all markers found (image px, as detected, before undistortion).
        homography: the floor homography in use (None until the corners were seen).
        full_search: whether the whole frame was searched.
        rejected: measurements rejected as impossible jumps in this frame.
        unknown_ids: ids found that are neither corner nor robot markers.
        duplicates: robot ids seen more than once (the one nearest the track was kept).
    """

    t: float
    poses: list[TrackedPose]
    measurements: dict[int, Measurement]
    detections: Detections
    homography: ArenaHomography | None
    full_search: bool
    rejected: int = 0
    unknown_ids: tuple[int, ...] = ()
    duplicates: int = 0

    @property
    def detected_robots(self) -> tuple[int, ...]:
        """Robots measured in this frame."""
        return tuple(sorted(self.measurements))


@dataclass
class _Seen:
    centre: np.ndarray      # image px (as detected)
    radius: float           # px, centre to the farthest corner
    t: float


@dataclass
class ArenaTracker:
    """The tracker for one camera.

    Args:
        config: arena and tracking configuration.
        calibration: optional camera calibration (intrinsics, distortion); scaled to the
            frame size if that differs. Without it, ``config.camera.focal_px`` (if set) gives
            an ideal camera; with neither, marker heights cannot be corrected.
    """

    config: TrackerConfig
    calibration: CameraCalibration | None = None
    tracker: PoseTracker = field(init=False)

    def __post_init__(self) -> None:
        cfg = self.config
        self.detector = MarkerDetector(cfg.dictionary, cfg.detection)
        self.tracker = PoseTracker(cfg.robot_numbers, cfg.tracking, cfg.arena)
        self._robot_of = cfg.robot_markers.robot_of_marker
        self._corner_ids = {m.id for m in cfg.corner_markers.markers}
        self._size: tuple[int, int] | None = None
        self._calib: CameraCalibration | None = None
        self.homography: ArenaHomography | None = None
        self._frames_since_full = 0
        self._seen: dict[int, _Seen] = {}
        self.frames = 0

    # ------------------------------------------------------------------ configuration
    def set_tracking(self, params) -> None:
        """Replace the continuity parameters (validated TrackingParams) at run time."""
        self.tracker.params = params

    def set_calibration(self, calibration: CameraCalibration | None) -> None:
        """Replace the camera calibration (e.g. from a CameraInfo); the homography is refitted.

        The tracks are kept (they are in arena metres); the next frame is searched whole.
        """
        self.calibration = calibration
        self._size = None

    def _frame_calibration(self, width: int, height: int) -> CameraCalibration | None:
        if self._size != (width, height):
            self._size = (width, height)
            if self.calibration is not None:
                self._calib = self.calibration.for_size(width, height)
            elif self.config.camera.focal_px is not None:
                self._calib = CameraCalibration.from_focal(self.config.camera.focal_px,
                                                           width, height)
            else:
                self._calib = None
            self.homography = None
            self._seen.clear()
        return self._calib

    @property
    def knows_heights(self) -> bool:
        """Whether marker heights are corrected (needs intrinsics and a homography)."""
        return self.homography is not None and self.homography.knows_heights

    # ------------------------------------------------------------------ one frame
    def _rois(self, t: float, width: int, height: int) -> list[tuple[int, int, int, int]]:
        p = self.config.tracking
        margin = self.config.detection.roi_margin_px
        rois = []
        cap = max(width, height) // 4
        for robot, s in self._seen.items():
            dt = t - s.t
            if dt > p.max_age_s or dt < 0:
                continue
            grow = 0.0
            if self.homography is not None:
                m = self.tracker.last_seen(robot)
                if m is not None:
                    ppm = self.homography.px_per_m(m[0].x, m[0].y)
                    grow = p.max_speed_mps * dt * ppm
            half = s.radius + grow + margin
            half = min(int(math.ceil(half / 8.0)) * 8, cap)
            cx, cy = int(round(s.centre[0])), int(round(s.centre[1]))
            rois.append((cx - half, cy - half, cx + half, cy + half))
        return rois

    def process(self, frame: np.ndarray, t: float) -> FrameResult:
        """Track the robots in one frame (grey, BGR or BGRA uint8) taken at time ``t`` (s)."""
        gray = to_gray(frame)
        height, width = gray.shape[:2]
        calib = self._frame_calibration(width, height)
        det_cfg = self.config.detection
        full = (not det_cfg.roi_tracking or self.homography is None
                or self._frames_since_full + 1 >= det_cfg.full_search_every)
        rois = [] if full else self._rois(t, width, height)
        # no window to search (every track older than max_age_s, e.g. after a gap in the
        # frames): search the whole frame rather than nothing
        full = full or not rois
        if full:
            det = self.detector.detect(gray)
            self._frames_since_full = 0
        else:
            det = self.detector.detect_rois(gray, rois)
            self._frames_since_full += 1
        self.frames += 1
        und = undistort_points(det.corners, calib) if calib is not None else det.corners
        if full:
            is_corner = np.array([int(i) in self._corner_ids for i in det.ids], bool)
            h = fit_homography(det.ids[is_corner], und[is_corner], self.config.corner_markers,
                               None if calib is None else calib.camera_matrix)
            if h is not None:
                self.homography = h
        known = self._corner_ids | set(self._robot_of)
        unknown = tuple(sorted({int(i) for i in det.ids if int(i) not in known}))
        meas, rows, duplicates = self._measure(det, und)
        before = self.tracker.rejected_jumps
        poses = self.tracker.update(t, meas)
        rejected = self.tracker.rejected_jumps - before
        for pose in poses:
            if pose.detected:
                c = det.corners[rows[pose.robot]]
                centre = c.mean(axis=0)
                self._seen[pose.robot] = _Seen(
                    centre, float(np.max(np.linalg.norm(c - centre, axis=1))), t)
        return FrameResult(t, poses, meas, det, self.homography, full, rejected, unknown,
                           duplicates)

    def _measure(self, det: Detections,
                 und: np.ndarray) -> tuple[dict[int, Measurement], dict[int, int], int]:
        """Robot -> measurement, robot -> detection row, and the count of repeated ids."""
        meas: dict[int, Measurement] = {}
        rows: dict[int, int] = {}
        duplicates = 0
        if self.homography is None:
            return meas, rows, 0
        rm = self.config.robot_markers
        offset = math.radians(rm.yaw_offset_deg)
        robot_rows = [k for k, i in enumerate(det.ids) if int(i) in self._robot_of]
        if not robot_rows:
            return meas, rows, 0
        arena = self.homography.to_arena(und[robot_rows], rm.height_m)
        poses = marker_poses(arena, offset)
        for k, (x, y, yaw) in zip(robot_rows, poses):
            mid = int(det.ids[k])
            robot = self._robot_of[mid]
            m = Measurement(robot, mid, float(x), float(y), float(yaw))
            if robot in meas:
                duplicates += 1
                last = self.tracker.last_seen(robot)
                if last is None:
                    continue
                ref = last[0]
                old = meas[robot]
                if math.hypot(m.x - ref.x, m.y - ref.y) >= math.hypot(old.x - ref.x,
                                                                       old.y - ref.y):
                    continue
            meas[robot] = m
            rows[robot] = k
        return meas, rows, duplicates
