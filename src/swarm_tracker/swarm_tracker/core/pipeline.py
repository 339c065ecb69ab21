"""One frame in, robot poses out: detection, undistortion, homography, pose, continuity.

``ArenaTracker.process(frame, t)`` is the whole tracker for one frame; ``camera_node`` and
``swarm-analysis track`` only feed it frames and times.

Search strategy (``config.detection``): a full-frame search on the first frame, whenever
``full_search_period_s`` of frame time have passed since the last one, while no homography is
known, and whenever no robot has a recent enough pose to put a window around (after a gap in
the frames). While a configured robot has no track (never seen, or lost for longer than
``max_age_s``) the full search comes sooner, ``untracked_search_period_s`` after the last one
(doubled after every such search that does not find it, up to ``full_search_period_s``: a
robot that is not in view costs little), and the first ``WIDE_SEARCHES`` (3) of them in a
row are repeated with more threshold windows (``MarkerDetector.detect(wide=True)``). In
between (``roi_tracking``) only windows around every tracked robot's last image position are
searched (confirmed or tentative, found in the
latest frame or missed since, up to ``max_age_s``), grown by how far it may have driven since
(``max_speed_mps``). The camera is fixed, so the homography is refitted at each full search
(from the corner markers seen then) and kept in between.

Second pass (``second_pass``): the window of every tracked robot whose marker the first pass
did not find is searched again, upscaled, with several threshold windows
(``MarkerDetector.detect_hard``); only the missed robots' ids are taken from it.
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

MAX_CANDIDATES = 16     # undecoded squares searched again per full search, at most
WIDE_SEARCHES = 3       # acquisition searches in a row with more threshold windows, at most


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
        second_pass: robots found only by the second pass (or the acquisition search) in
            this frame.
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
    second_pass: tuple[int, ...] = ()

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
        ids = [m.id for m in cfg.corner_markers.markers] + [m for _, m in cfg.robot_markers.ids]
        self.detector = MarkerDetector(cfg.dictionary, cfg.detection, ids)
        self.tracker = PoseTracker(cfg.robot_numbers, cfg.tracking, cfg.arena)
        self._robot_of = cfg.robot_markers.robot_of_marker
        self._marker_of = dict(cfg.robot_markers.ids)
        self._corner_ids = {m.id for m in cfg.corner_markers.markers}
        self._size: tuple[int, int] | None = None
        self._calib: CameraCalibration | None = None
        self.homography: ArenaHomography | None = None
        self._t_full: float | None = None
        self._acq_misses = 0        # acquisition searches in a row that found no new robot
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
    def _rois(self, t: float, width: int,
              height: int) -> dict[int, tuple[int, int, int, int]]:
        """Robot -> search window, for every tracked robot seen within ``max_age_s``."""
        p = self.config.tracking
        margin = self.config.detection.roi_margin_px
        rois = {}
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
            rois[robot] = (cx - half, cy - half, cx + half, cy + half)
        return rois

    def _candidate_rois(self, found: Detections) -> list[tuple[int, int, int, int]]:
        """Windows around the undecoded squares of the last full search that could be robot
        markers: perimeter within a factor 1.5 of a robot marker's, not on a marker already
        found (its white plate), at most ``MAX_CANDIDATES``. None before a homography is known
        (the expected size is unknown then)."""
        cand = self.detector.rejected
        if not len(cand) or self.homography is None:
            return []
        per = np.sum(np.linalg.norm(cand - np.roll(cand, 1, axis=1), axis=2), axis=1)
        c = self.config.arena.size_m / 2
        expect = 4 * self.config.robot_markers.size_m * self.homography.px_per_m(
            c, c, self.config.robot_markers.height_m)
        centres = cand.mean(axis=1)
        ok = (per > expect / 1.5) & (per < expect * 1.5)
        if len(found):
            fc = found.corners.mean(axis=1)
            near = np.linalg.norm(centres[:, None, :] - fc[None, :, :], axis=2) < expect / 4
            ok &= ~near.any(axis=1)
        margin = self.config.detection.roi_margin_px
        rois = []
        for c, centre in zip(cand[ok][:MAX_CANDIDATES], centres[ok][:MAX_CANDIDATES]):
            half = int(math.ceil(np.max(np.linalg.norm(c - centre, axis=1)))) + margin
            cx, cy = int(round(centre[0])), int(round(centre[1]))
            rois.append((cx - half, cy - half, cx + half, cy + half))
        return rois

    def process(self, frame: np.ndarray, t: float) -> FrameResult:
        """Track the robots in one frame (grey, BGR or BGRA uint8) taken at time ``t`` (s)."""
        gray = to_gray(frame)
        height, width = gray.shape[:2]
        calib = self._frame_calibration(width, height)
        det_cfg = self.config.detection
        windows = self._rois(t, width, height)
        since = None if self._t_full is None or t < self._t_full else t - self._t_full
        period = det_cfg.full_search_period_s
        if len(windows) < len(self._marker_of):
            # a robot without a track: search sooner, backing off (x2 per search that does
            # not find it, up to full_search_period_s) in case it is not in view at all
            period = min(det_cfg.untracked_search_period_s * 2.0 ** self._acq_misses, period)
        full = (not det_cfg.roi_tracking or self.homography is None or since is None
                or since >= period)
        # no window to search (every track older than max_age_s, e.g. after a gap in the
        # frames): search the whole frame rather than nothing
        full = full or not windows
        if full:
            det = self.detector.detect(gray)
            self._t_full = t
        else:
            det = self.detector.detect_rois(gray, list(windows.values()))
        if full:
            is_corner = np.array([int(i) in self._corner_ids for i in det.ids], bool)
            cu = det.corners[is_corner]
            cu = undistort_points(cu, calib) if calib is not None and len(cu) else cu
            h = fit_homography(det.ids[is_corner], cu, self.config.corner_markers,
                               None if calib is None else calib.camera_matrix)
            if h is not None:
                self.homography = h
        second: tuple[int, ...] = ()
        acquired: set[int] = set()
        if det_cfg.second_pass:
            found = {int(i) for i in det.ids}
            missed = {r: roi for r, roi in windows.items() if self._marker_of[r] not in found}
            wanted = {self._marker_of[r] for r in missed}
            rois = list(missed.values())
            untracked = [m for r, m in self._marker_of.items()
                         if r not in windows and m not in found]
            if full and untracked:
                # robots without a track: the frame again with more threshold windows, then
                # the squares that search found but could not read
                wide = (self.detector.detect(gray, wide=True)
                        if self._acq_misses < WIDE_SEARCHES else Detections.empty())
                keep = np.array([int(i) in set(untracked) for i in wide.ids], bool)
                if keep.any():
                    det = Detections(np.concatenate([det.ids, wide.ids[keep]]),
                                     np.concatenate([det.corners, wide.corners[keep]]))
                    acquired |= {self._robot_of[int(i)] for i in wide.ids[keep]}
                still = set(untracked) - {int(i) for i in wide.ids}
                if still:
                    rois += self._candidate_rois(det)
                    wanted |= still
            if rois:
                extra = self.detector.detect_hard(gray, rois, wanted)
                keep = np.array([int(i) in wanted for i in extra.ids], bool)
                if keep.any():
                    extra = extra.select(keep)
                    acquired |= {self._robot_of[int(i)] for i in extra.ids}
                    det = Detections(np.concatenate([det.ids, extra.ids]),
                                     np.concatenate([det.corners, extra.corners]))
            second = tuple(sorted(acquired))
            if full and untracked:
                newly = {self._marker_of[r] for r in acquired} & set(untracked)
                self._acq_misses = 0 if newly else self._acq_misses + 1
            elif full:
                self._acq_misses = 0
        self.frames += 1
        und = undistort_points(det.corners, calib) if calib is not None else det.corners
        known = self._corner_ids | set(self._robot_of)
        unknown = tuple(sorted({int(i) for i in det.ids if int(i) not in known}))
        meas, rows, duplicates = self._measure(det, und)
        before = self.tracker.rejected_jumps
        poses = self.tracker.update(t, meas)
        rejected = self.tracker.rejected_jumps - before
        for robot, k in rows.items():
            last = self.tracker.last_seen(robot)
            if last is not None and last[1] == t:        # accepted, or a tentative read
                c = det.corners[k]
                centre = c.mean(axis=0)
                self._seen[robot] = _Seen(
                    centre, float(np.max(np.linalg.norm(c - centre, axis=1))), t)
        return FrameResult(t, poses, meas, det, self.homography, full, rejected, unknown,
                           duplicates, second)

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
