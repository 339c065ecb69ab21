"""ArUco marker detection with OpenCV's ``cv2.aruco.ArucoDetector`` (OpenCV >= 4.7 API).

``MarkerDetector.detect`` searches a whole grey frame; ``detect_rois`` searches only windows of
it (around where markers were last seen) and returns full-frame coordinates. Detector settings
that OpenCV expresses relative to the image size (``minMarkerPerimeterRate``) are converted from
the config's pixel values for each window size, one cached ``ArucoDetector`` per size class.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import cv2
import numpy as np

from .config import DetectionParams

_REFINE = {
    'none': cv2.aruco.CORNER_REFINE_NONE,
    'subpix': cv2.aruco.CORNER_REFINE_SUBPIX,
    'contour': cv2.aruco.CORNER_REFINE_CONTOUR,
}


@dataclass(frozen=True, eq=False)
class Detections:
    """Markers found in one frame: ``ids`` (k,) int and ``corners`` (k, 4, 2) float64 px.

    Corners are in OpenCV's order: clockwise from the marker's own top-left.
    """

    ids: np.ndarray
    corners: np.ndarray

    @classmethod
    def empty(cls) -> 'Detections':
        """No markers."""
        return cls(np.zeros(0, np.int64), np.zeros((0, 4, 2)))

    def __len__(self) -> int:
        return int(self.ids.size)

    def select(self, mask: np.ndarray) -> 'Detections':
        """The detections where ``mask`` is True."""
        return Detections(self.ids[mask], self.corners[mask])


def _gray(frame: np.ndarray) -> np.ndarray:
    if frame.ndim == 2:
        return frame
    if frame.ndim == 3 and frame.shape[2] == 1:
        return frame[..., 0]
    if frame.ndim == 3 and frame.shape[2] == 3:
        return cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
    if frame.ndim == 3 and frame.shape[2] == 4:
        return cv2.cvtColor(frame, cv2.COLOR_BGRA2GRAY)
    raise ValueError(f'frame has shape {frame.shape}: expected (h, w), (h, w, 1|3|4)')


def to_gray(frame: np.ndarray) -> np.ndarray:
    """A uint8 grey view/copy of a grey, BGR or BGRA frame."""
    g = _gray(np.asarray(frame))
    if g.dtype != np.uint8:
        raise ValueError(f'frame has dtype {g.dtype}: expected uint8')
    return g


class MarkerDetector:
    """Detects the markers of one predefined dictionary.

    Args:
        dictionary: a ``cv2.aruco`` predefined dictionary name, e.g. 'DICT_4X4_50'.
        params: detection settings.
    """

    def __init__(self, dictionary: str, params: DetectionParams):
        self.params = params
        self._dict = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dictionary))
        self._detectors: dict[int, cv2.aruco.ArucoDetector] = {}

    def _parameters(self, max_side: int) -> cv2.aruco.DetectorParameters:
        p = self.params
        d = cv2.aruco.DetectorParameters()
        d.adaptiveThreshWinSizeMin = p.adaptive_win_min
        d.adaptiveThreshWinSizeMax = p.adaptive_win_max
        d.adaptiveThreshWinSizeStep = p.adaptive_win_step
        d.adaptiveThreshConstant = p.adaptive_constant
        d.minMarkerPerimeterRate = min(p.min_marker_perimeter_px / max_side, 4.0)
        d.maxMarkerPerimeterRate = 4.0
        d.errorCorrectionRate = p.error_correction_rate
        d.perspectiveRemovePixelPerCell = p.pixels_per_cell
        d.perspectiveRemoveIgnoredMarginPerCell = p.cell_margin
        d.cornerRefinementMethod = _REFINE[p.corner_refinement]
        return d

    def _detector(self, max_side: int) -> cv2.aruco.ArucoDetector:
        key = int(max_side)
        det = self._detectors.get(key)
        if det is None:
            det = cv2.aruco.ArucoDetector(self._dict, self._parameters(key))
            self._detectors[key] = det
        return det

    def detect(self, gray: np.ndarray) -> Detections:
        """All markers in a whole grey frame."""
        return self._run(gray, 0, 0)

    def _run(self, gray: np.ndarray, x0: int, y0: int) -> Detections:
        h, w = gray.shape[:2]
        corners, ids, _ = self._detector(max(h, w)).detectMarkers(gray)
        if ids is None or len(ids) == 0:
            return Detections.empty()
        c = np.asarray(corners, dtype=np.float64).reshape(-1, 4, 2)
        c[..., 0] += x0
        c[..., 1] += y0
        return Detections(np.asarray(ids, dtype=np.int64).ravel(), c)

    def detect_rois(self, gray: np.ndarray,
                    rois: Sequence[tuple[int, int, int, int]]) -> Detections:
        """Markers inside the windows ``(x0, y0, x1, y1)`` (px, end exclusive), merged.

        A marker seen in two overlapping windows is reported once (same id, centres < 2 px
        apart).
        """
        h, w = gray.shape[:2]
        ids: list[np.ndarray] = []
        corners: list[np.ndarray] = []
        for x0, y0, x1, y1 in rois:
            x0, y0 = max(int(x0), 0), max(int(y0), 0)
            x1, y1 = min(int(x1), w), min(int(y1), h)
            if x1 - x0 < 8 or y1 - y0 < 8:
                continue
            d = self._run(gray[y0:y1, x0:x1], x0, y0)
            if len(d):
                ids.append(d.ids)
                corners.append(d.corners)
        if not ids:
            return Detections.empty()
        return dedupe(Detections(np.concatenate(ids), np.concatenate(corners)))


def dedupe(det: Detections, tol_px: float = 2.0) -> Detections:
    """Drop repeated detections of one marker (same id, centres within ``tol_px``)."""
    if len(det) < 2:
        return det
    centres = det.corners.mean(axis=1)
    keep = np.ones(len(det), bool)
    for i in range(len(det)):
        if not keep[i]:
            continue
        same = (det.ids == det.ids[i]) & keep
        same[i] = False
        close = np.linalg.norm(centres - centres[i], axis=1) < tol_px
        keep[same & close] = False
    return det.select(keep)
