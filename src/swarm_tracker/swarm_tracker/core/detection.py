"""ArUco marker detection with OpenCV's ``cv2.aruco.ArucoDetector`` (OpenCV >= 4.7 API).

``MarkerDetector.detect`` searches a whole grey frame; ``detect_rois`` searches only windows of
it (around where markers were last seen) and returns full-frame coordinates; ``detect_hard``
searches windows once more, upscaled and with several threshold windows (the second pass for
markers the first one missed). Detector settings that OpenCV expresses relative to the image
size (``minMarkerPerimeterRate``) are converted from the config's pixel values for each window
size, one cached ``ArucoDetector`` per size class.

Before detection the camera's tone curve is undone (``linear_gamma``, a look-up table): blur
acts in linear light, so in encoded values a blurred edge is lopsided (white spreads into the
black cells); in linear values the threshold lies half-way again.

With ``roster_dictionary`` the markers are decoded against a ``cv2.aruco.Dictionary`` made of
only the configured ids' bits (``roster_dictionary``), whose larger minimum distance lets
OpenCV correct more bit errors safely; OpenCV's ``errorCorrectionRate`` corrects
``int(maxCorrectionBits * rate)`` bits (see ``config.DetectionParams``).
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


def hamming_min_distance(bits: Sequence[np.ndarray]) -> int:
    """Smallest bit distance between markers, over all 4 rotations (and a marker and its own
    rotations), as OpenCV's dictionary generation counts it."""
    best = None
    for i, a in enumerate(bits):
        for j in range(i, len(bits)):
            for k in range(1 if i == j else 0, 4):
                d = int(np.count_nonzero(a != np.rot90(bits[j], k)))
                if i == j and d == 0:
                    continue              # a rotation-symmetric marker (none in ArUco's sets)
                best = d if best is None else min(best, d)
    return 0 if best is None else best


def roster_dictionary(dictionary: str,
                      ids: Sequence[int]) -> tuple[cv2.aruco.Dictionary, np.ndarray]:
    """A dictionary of only ``ids`` of the predefined ``dictionary``, and its index -> id map.

    Its ``maxCorrectionBits`` is ``(d - 1) // 2`` for the roster's minimum distance d: up to
    that many wrong bits still decode to the nearest (right) marker.
    """
    full = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dictionary))
    ids = np.array(sorted(set(int(i) for i in ids)), dtype=np.int64)
    n = full.markerSize
    bits = [full.getBitsFromByteList(full.bytesList[i:i + 1], n) for i in ids]
    dmin = hamming_min_distance(bits)
    d = cv2.aruco.Dictionary(full.bytesList[ids], n, max((dmin - 1) // 2, 0))
    return d, ids


def linear_lut(gamma: float) -> np.ndarray | None:
    """The 8-bit look-up table grey -> 255 (grey / 255) ** gamma (None for gamma 1)."""
    if gamma == 1.0:
        return None
    x = np.arange(256) / 255.0
    return np.clip(np.round(x ** gamma * 255.0), 0, 255).astype(np.uint8)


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
    """Detects the markers of one predefined dictionary (or of its roster subset).

    Args:
        dictionary: a ``cv2.aruco`` predefined dictionary name, e.g. 'DICT_4X4_50'.
        params: detection settings.
        ids: the marker ids in use (corner and robot markers); with
            ``params.roster_dictionary`` only these are decoded.
    """

    def __init__(self, dictionary: str, params: DetectionParams,
                 ids: Sequence[int] | None = None):
        self.params = params
        if params.roster_dictionary and ids:
            self._dict, self._id_of = roster_dictionary(dictionary, ids)
        else:
            self._dict = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dictionary))
            self._id_of = None
        self._lut = linear_lut(params.linear_gamma)
        self.rejected = np.zeros((0, 4, 2))     # squares of the last ``detect`` not decoded
        self._detectors: dict[tuple, cv2.aruco.ArucoDetector] = {}

    @property
    def max_correction_bits(self) -> int:
        """Bits the dictionary in use can correct at ``error_correction_rate`` 1."""
        return int(self._dict.maxCorrectionBits)

    @property
    def corrected_bits(self) -> int:
        """Bits actually corrected: int(maxCorrectionBits * error_correction_rate)."""
        return int(self._dict.maxCorrectionBits * self.params.error_correction_rate)

    def _parameters(self, max_side: int, mode: str,
                    constant: float) -> cv2.aruco.DetectorParameters:
        p = self.params
        d = cv2.aruco.DetectorParameters()
        up = p.second_pass_upscale if mode == 'hard' else 1
        if mode == 'hard':
            d.adaptiveThreshWinSizeMin = p.second_pass_win_min
            d.adaptiveThreshWinSizeMax = p.second_pass_win_max
            d.adaptiveThreshWinSizeStep = 10
        elif mode == 'wide':
            d.adaptiveThreshWinSizeMin, d.adaptiveThreshWinSizeMax = 5, 25
            d.adaptiveThreshWinSizeStep = 10
        else:
            d.adaptiveThreshWinSizeMin = p.adaptive_win_min
            d.adaptiveThreshWinSizeMax = p.adaptive_win_max
            d.adaptiveThreshWinSizeStep = p.adaptive_win_step
        d.adaptiveThreshConstant = constant
        d.minMarkerPerimeterRate = min(p.min_marker_perimeter_px * up / max_side, 4.0)
        d.maxMarkerPerimeterRate = 4.0
        d.errorCorrectionRate = p.error_correction_rate
        d.perspectiveRemovePixelPerCell = p.pixels_per_cell
        d.perspectiveRemoveIgnoredMarginPerCell = p.cell_margin
        d.cornerRefinementMethod = _REFINE[p.corner_refinement]
        return d

    def _detector(self, max_side: int, mode: str = 'first',
                  constant: float | None = None) -> cv2.aruco.ArucoDetector:
        key = (int(max_side), mode,
               self.params.adaptive_constant if constant is None else float(constant))
        det = self._detectors.get(key)
        if det is None:
            det = cv2.aruco.ArucoDetector(self._dict, self._parameters(*key))
            self._detectors[key] = det
        return det

    def linearise(self, gray: np.ndarray) -> np.ndarray:
        """The grey frame with the tone curve undone (``linear_gamma``)."""
        return gray if self._lut is None else cv2.LUT(gray, self._lut)

    def detect(self, gray: np.ndarray, wide: bool = False) -> Detections:
        """All markers in a whole grey frame; the squares found but not decoded are kept in
        ``rejected`` (k, 4, 2) px, as candidates for ``detect_hard``. ``wide``: with
        adaptive-threshold windows 5, 15 and 25 px instead of the configured ones (the
        acquisition search for robots without a track: ~2-3x the time)."""
        return self._run(self.linearise(gray), 0, 0, keep_rejected=True,
                         mode='wide' if wide else 'first')

    def _run(self, lin: np.ndarray, x0: int, y0: int, up: int = 1,
             keep_rejected: bool = False, variant: tuple[float, float] | None = None,
             mode: str = 'first') -> Detections:
        h, w = lin.shape[:2]
        constant = None
        if up > 1:
            lin = cv2.resize(lin, (w * up, h * up), interpolation=cv2.INTER_CUBIC)
        if variant is not None:
            constant, sharpen = variant
            if sharpen > 0:
                f = lin.astype(np.float32)
                f += sharpen * (f - cv2.GaussianBlur(f, (0, 0), float(up)))
                lin = np.clip(f, 0, 255).astype(np.uint8)
        corners, ids, rejected = self._detector(max(h, w) * up, 'hard' if up > 1 else mode,
                                                constant).detectMarkers(lin)
        if keep_rejected:
            self.rejected = (np.asarray(rejected, dtype=np.float64).reshape(-1, 4, 2)
                             if len(rejected) else np.zeros((0, 4, 2)))
        if ids is None or len(ids) == 0:
            return Detections.empty()
        c = np.asarray(corners, dtype=np.float64).reshape(-1, 4, 2)
        if up > 1:                     # pixel centres: x_src = (x_dst + 0.5) / up - 0.5
            c = (c + 0.5) / up - 0.5
        c[..., 0] += x0
        c[..., 1] += y0
        idx = np.asarray(ids, dtype=np.int64).ravel()
        if self._id_of is not None:
            idx = self._id_of[idx]
        return Detections(idx, c)

    def _windows(self, gray: np.ndarray, rois: Sequence[tuple[int, int, int, int]],
                 up: int, wanted: set[int] | None = None) -> Detections:
        h, w = gray.shape[:2]
        ids: list[np.ndarray] = []
        corners: list[np.ndarray] = []
        variants = _hard_variants(self.params) if up > 1 else (None,)
        for x0, y0, x1, y1 in rois:
            x0, y0 = max(int(x0), 0), max(int(y0), 0)
            x1, y1 = min(int(x1), w), min(int(y1), h)
            if x1 - x0 < 8 or y1 - y0 < 8:
                continue
            lin = self.linearise(gray[y0:y1, x0:x1])
            for variant in variants:
                d = self._run(lin, x0, y0, up, variant=variant)
                if len(d):
                    ids.append(d.ids)
                    corners.append(d.corners)
                if wanted is None or any(int(i) in wanted for i in d.ids):
                    break
        if not ids:
            return Detections.empty()
        return dedupe(Detections(np.concatenate(ids), np.concatenate(corners)))

    def detect_rois(self, gray: np.ndarray,
                    rois: Sequence[tuple[int, int, int, int]]) -> Detections:
        """Markers inside the windows ``(x0, y0, x1, y1)`` (px, end exclusive), merged.

        A marker seen in two overlapping windows is reported once (same id, centres < 2 px
        apart).
        """
        return self._windows(gray, rois, 1)

    def detect_hard(self, gray: np.ndarray, rois: Sequence[tuple[int, int, int, int]],
                    wanted: set[int] | None = None) -> Detections:
        """The second pass: each window upscaled ``second_pass_upscale`` times (cubic) and
        searched with adaptive-threshold windows ``second_pass_win_min..max``: first sharpened
        (unsharp mask, amount 0.7) at ``adaptive_constant``, then, where no ``wanted`` id was
        found, unsharpened at constant 3 (a softer threshold for low-contrast cells)."""
        return self._windows(gray, rois, self.params.second_pass_upscale, wanted)


def _hard_variants(p: DetectionParams) -> tuple[tuple[float, float], ...]:
    """(adaptive constant, unsharp amount) of the second pass's tries, in order."""
    return ((p.adaptive_constant, 0.7), (3.0, 0.0))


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
