"""Arena and tracking configuration: frozen, validated dataclasses and their YAML form.

One YAML file (``config/arena.yaml``) describes the physical set-up the tracker looks at: the
ArUco dictionary, the arena and its tiles, the corner markers (ids, centres in arena metres,
orientation, size), the robot markers (size, height above the floor, robot number -> marker id)
and the detection and tracking settings. The dataclass defaults equal that file.

Coordinates: the arena frame has its origin at one corner, x along the tile columns, y along the
tile rows, z up towards the camera (right-handed), in metres. A marker's ``yaw`` is the direction
its top edge faces (the edge from the first to the second corner OpenCV returns), measured from
+x towards +y. A robot's yaw is its marker's yaw plus ``robot_markers.yaw_offset_deg``.

Errors: a bad value raises ``ValueError`` whose message names the key (``tracking.max_speed_mps``),
the value and the allowed range; an unknown key names itself and lists the allowed ones.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
import math
from pathlib import Path
from typing import Any, Mapping

import yaml

# Predefined dictionaries accepted by name, with how many markers each holds (explicit registry).
DICTIONARIES: dict[str, int] = {
    'DICT_4X4_50': 50, 'DICT_4X4_100': 100, 'DICT_4X4_250': 250, 'DICT_4X4_1000': 1000,
    'DICT_5X5_50': 50, 'DICT_5X5_100': 100, 'DICT_5X5_250': 250, 'DICT_5X5_1000': 1000,
    'DICT_6X6_50': 50, 'DICT_6X6_100': 100, 'DICT_6X6_250': 250, 'DICT_6X6_1000': 1000,
    'DICT_7X7_50': 50, 'DICT_7X7_100': 100, 'DICT_7X7_250': 250, 'DICT_7X7_1000': 1000,
    'DICT_ARUCO_ORIGINAL': 1024, 'DICT_APRILTAG_16h5': 30, 'DICT_APRILTAG_25h9': 35,
    'DICT_APRILTAG_36h10': 2320, 'DICT_APRILTAG_36h11': 587,
}

CORNER_REFINEMENTS = ('none', 'subpix', 'contour')

# The default config file in the source tree; installed, it is share/swarm_tracker/config/.
SOURCE_CONFIG_PATH = Path(__file__).resolve().parents[2] / 'config' / 'arena.yaml'


def default_config_path() -> Path | None:
    """The packaged ``config/arena.yaml``: the source tree's, else the installed share's."""
    if SOURCE_CONFIG_PATH.is_file():
        return SOURCE_CONFIG_PATH
    try:
        from ament_index_python.packages import get_package_share_directory
        share = Path(get_package_share_directory('swarm_tracker')) / 'config' / 'arena.yaml'
    except (ImportError, LookupError, ValueError):
        return None
    return share if share.is_file() else None


def _check_range(name: str, value: float, lo: float, hi: float, *, lo_open: bool = False,
                 hi_open: bool = False) -> None:
    """Raise ValueError naming ``name`` when ``value`` lies outside the interval."""
    left = '(' if lo_open else '['
    right = ')' if hi_open else ']'
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        raise ValueError(f'{name}={value!r} is not a number: must be in '
                         f'{left}{lo:g}, {hi:g}{right}')
    if (not math.isfinite(value) or value < lo or value > hi or (lo_open and value == lo)
            or (hi_open and value == hi)):
        raise ValueError(f'{name}={value!r} is out of range: must be in '
                         f'{left}{lo:g}, {hi:g}{right}')


def _check_int(name: str, value: Any, lo: int, hi: int) -> None:
    if not isinstance(value, int) or isinstance(value, bool) or not lo <= value <= hi:
        raise ValueError(f'{name}={value!r} is out of range: must be an integer in [{lo}, {hi}]')


@dataclass(frozen=True)
class ArenaParams:
    """The inspected surface: a square of ``tiles_per_side`` x ``tiles_per_side`` tiles."""

    size_m: float = 1.0
    tiles_per_side: int = 5

    def __post_init__(self) -> None:
        _check_range('size_m', self.size_m, 0.05, 100.0)
        _check_int('tiles_per_side', self.tiles_per_side, 1, 1000)

    @property
    def tile_m(self) -> float:
        """Edge length of one tile (m)."""
        return self.size_m / self.tiles_per_side


@dataclass(frozen=True)
class CornerMarker:
    """One fixed marker that anchors the image-to-arena homography."""

    id: int
    x: float
    y: float
    yaw_deg: float = 90.0

    def __post_init__(self) -> None:
        _check_int('id', self.id, 0, 100000)
        _check_range('x', self.x, -100.0, 100.0)
        _check_range('y', self.y, -100.0, 100.0)
        _check_range('yaw_deg', self.yaw_deg, -360.0, 360.0)


_DEFAULT_CORNERS = (
    CornerMarker(0, -0.035, -0.035),
    CornerMarker(1, 1.035, -0.035),
    CornerMarker(2, 1.035, 1.035),
    CornerMarker(3, -0.035, 1.035),
)


@dataclass(frozen=True)
class CornerMarkers:
    """The corner markers: size, how many must be seen for a fresh homography, placements."""

    size_m: float = 0.05
    min_visible: int = 3
    markers: tuple[CornerMarker, ...] = _DEFAULT_CORNERS

    def __post_init__(self) -> None:
        _check_range('size_m', self.size_m, 0.001, 10.0)
        object.__setattr__(self, 'markers', tuple(self.markers))
        if len(self.markers) < 1:
            raise ValueError('markers=[] is not allowed: at least one corner marker is needed')
        _check_int('min_visible', self.min_visible, 1, len(self.markers))
        ids = [m.id for m in self.markers]
        if len(set(ids)) != len(ids):
            raise ValueError(f'markers: ids {ids} are not unique')


_DEFAULT_ROBOTS = ((1, 10), (2, 11), (3, 6), (4, 39), (5, 14))


@dataclass(frozen=True)
class RobotMarkers:
    """The markers on the robots: size, height of the marker above the floor, yaw offset, ids.

    ``ids`` maps robot number -> marker id (as pairs, sorted by robot number). The defaults are
    the five robots of the real calibration runs (``Marker ID`` of CAL_1.csv).
    """

    size_m: float = 0.025
    height_m: float = 0.035
    yaw_offset_deg: float = 0.0
    ids: tuple[tuple[int, int], ...] = _DEFAULT_ROBOTS

    def __post_init__(self) -> None:
        _check_range('size_m', self.size_m, 0.001, 10.0)
        _check_range('height_m', self.height_m, 0.0, 10.0)
        _check_range('yaw_offset_deg', self.yaw_offset_deg, -360.0, 360.0)
        pairs = tuple(sorted((int(r), int(m)) for r, m in self.ids))
        object.__setattr__(self, 'ids', pairs)
        robots = [r for r, _ in pairs]
        markers = [m for _, m in pairs]
        for r in robots:
            _check_int('robot number', r, 1, 100000)
        if len(set(robots)) != len(robots):
            raise ValueError(f'ids: robot numbers {robots} are not unique')
        if len(set(markers)) != len(markers):
            raise ValueError(f'ids: marker ids {markers} are not unique')

    @property
    def robot_of_marker(self) -> dict[int, int]:
        """Marker id -> robot number."""
        return {m: r for r, m in self.ids}


@dataclass(frozen=True)
class CameraParams:
    """What is known about the camera without a calibration file.

    ``focal_px``: focal length in pixels at the frame size, principal point assumed at the image
    centre, no distortion. Needed (or a calibration file) to correct the parallax of markers
    that sit ``robot_markers.height_m`` above the floor; None = unknown (no correction).
    """

    focal_px: float | None = None

    def __post_init__(self) -> None:
        if self.focal_px is not None:
            _check_range('focal_px', self.focal_px, 1.0, 1e6)


@dataclass(frozen=True)
class DetectionParams:
    """ArUco detection settings (their measured effect: docs/tracking.md).

    ``corner_refinement``: 'none' | 'subpix' | 'contour' (OpenCV CORNER_REFINE_*).
    ``adaptive_win_min/max/step``: adaptive-threshold window sizes (px, odd); one window when
    min == max. ``adaptive_constant``: subtracted from the window mean before thresholding.
    ``min_marker_perimeter_px``: smallest marker perimeter searched (px).
    ``linear_gamma``: the exponent of the camera's tone curve, undone (grey ** gamma, by a
    look-up table) before detection, so that blur spreads black and white edges alike and the
    threshold lies half-way between ink and paper; 1.0 = frames used as they come. Webcams
    encode about like sRGB: 2.2.
    ``roster_dictionary``: decode against a dictionary of only the configured corner and robot
    markers (their bits taken from ``dictionary``; ids reported unchanged). Its minimum
    Hamming distance d is larger than the full dictionary's, so it can correct
    ``(d - 1) // 2`` bits instead of the full dictionary's ``maxCorrectionBits`` (1 for
    DICT_4X4_50); markers of other ids are then not reported (``unknown_ids`` stays empty).
    ``error_correction_rate``: OpenCV errorCorrectionRate: a read is accepted when at most
    ``int(maxCorrectionBits * rate)`` bits differ from a dictionary marker. With DICT_4X4_50
    (maxCorrectionBits 1) any rate below 1.0 corrects nothing: 0.6 gives int(0.6) = 0.
    ``pixels_per_cell``, ``cell_margin``: OpenCV perspectiveRemovePixelPerCell /
    perspectiveRemoveIgnoredMarginPerCell, how finely each bit cell is resampled and how much
    of its edge is ignored when reading it.
    ``roi_tracking``: between full-frame searches, search only windows around every tracked
    robot's last image position (including robots missed since), grown by how far it may have
    driven; ``full_search_period_s``: a full-frame search at least this often (s of frame time);
    ``untracked_search_period_s``: at least this often while a configured robot has no track
    (never seen, or lost for longer than ``tracking.max_age_s``);
    ``roi_margin_px``: margin added around the marker's predicted extent.
    ``second_pass``: search the window of every tracked robot that the first pass missed once
    more, upscaled ``second_pass_upscale`` times (cubic) with adaptive-threshold windows
    ``second_pass_win_min..max`` (step 10, px of the upscaled window).
    """

    corner_refinement: str = 'contour'
    adaptive_win_min: int = 7
    adaptive_win_max: int = 7
    adaptive_win_step: int = 10
    adaptive_constant: float = 7.0
    min_marker_perimeter_px: float = 40.0
    linear_gamma: float = 2.2
    roster_dictionary: bool = True
    error_correction_rate: float = 1.0
    pixels_per_cell: int = 8
    cell_margin: float = 0.3
    roi_tracking: bool = True
    full_search_period_s: float = 1.0
    untracked_search_period_s: float = 0.2
    roi_margin_px: int = 12
    second_pass: bool = True
    second_pass_upscale: int = 3
    second_pass_win_min: int = 5
    second_pass_win_max: int = 35

    def __post_init__(self) -> None:
        if self.corner_refinement not in CORNER_REFINEMENTS:
            raise ValueError(f'corner_refinement={self.corner_refinement!r} is not allowed: '
                             f'must be one of {CORNER_REFINEMENTS}')
        _check_int('adaptive_win_min', self.adaptive_win_min, 3, 255)
        _check_int('adaptive_win_max', self.adaptive_win_max, self.adaptive_win_min, 255)
        _check_int('adaptive_win_step', self.adaptive_win_step, 1, 255)
        _check_range('adaptive_constant', self.adaptive_constant, -255.0, 255.0)
        _check_range('min_marker_perimeter_px', self.min_marker_perimeter_px, 8.0, 1e5)
        _check_range('linear_gamma', self.linear_gamma, 0.2, 5.0)
        for name in ('roster_dictionary', 'roi_tracking', 'second_pass'):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f'{name}={getattr(self, name)!r} is not allowed: must be a bool')
        _check_range('error_correction_rate', self.error_correction_rate, 0.0, 1.0)
        _check_int('pixels_per_cell', self.pixels_per_cell, 1, 100)
        _check_range('cell_margin', self.cell_margin, 0.0, 0.5, hi_open=True)
        _check_range('full_search_period_s', self.full_search_period_s, 0.0, 1e6)
        _check_range('untracked_search_period_s', self.untracked_search_period_s, 0.0, 1e6)
        _check_int('roi_margin_px', self.roi_margin_px, 0, 10000)
        _check_int('second_pass_upscale', self.second_pass_upscale, 1, 8)
        _check_int('second_pass_win_min', self.second_pass_win_min, 3, 255)
        _check_int('second_pass_win_max', self.second_pass_win_max, self.second_pass_win_min,
                   255)


@dataclass(frozen=True)
class TrackingParams:
    """Tracking continuity.

    A measurement that would need a speed above ``max_speed_mps`` (plus ``jump_tolerance_m`` of
    measurement slack) since the robot's last accepted pose is rejected and counted. After
    ``reacquire_frames`` consecutive rejected measurements that agree with each other, the
    track jumps to them (a robot carried by hand). A robot without a track is reported only
    once ``confirm_frames`` reads in a row agree (same marker, each within the speed bound of
    the one before): one misread id never becomes a track. A pose older than ``max_age_s`` is
    dropped; a pose not measured in the latest frame is reported as stale (``detected``
    False, with its own stamp and age). The paper's robots drive at ~0.05 m/s.
    """

    max_speed_mps: float = 0.3
    jump_tolerance_m: float = 0.01
    max_age_s: float = 1.0
    reacquire_frames: int = 5
    confirm_frames: int = 2

    def __post_init__(self) -> None:
        _check_range('max_speed_mps', self.max_speed_mps, 0.0, 100.0, lo_open=True)
        _check_range('jump_tolerance_m', self.jump_tolerance_m, 0.0, 10.0)
        _check_range('max_age_s', self.max_age_s, 0.0, 1e6, lo_open=True)
        _check_int('reacquire_frames', self.reacquire_frames, 1, 100000)
        _check_int('confirm_frames', self.confirm_frames, 1, 100000)


@dataclass(frozen=True)
class TrackerConfig:
    """Everything the tracker needs to know about the arena, its markers and itself."""

    dictionary: str = 'DICT_4X4_50'
    arena: ArenaParams = field(default_factory=ArenaParams)
    corner_markers: CornerMarkers = field(default_factory=CornerMarkers)
    robot_markers: RobotMarkers = field(default_factory=RobotMarkers)
    camera: CameraParams = field(default_factory=CameraParams)
    detection: DetectionParams = field(default_factory=DetectionParams)
    tracking: TrackingParams = field(default_factory=TrackingParams)

    def __post_init__(self) -> None:
        if self.dictionary not in DICTIONARIES:
            raise ValueError(f'dictionary={self.dictionary!r} is not allowed: must be one of '
                             f'{sorted(DICTIONARIES)}')
        n = DICTIONARIES[self.dictionary]
        corner_ids = [m.id for m in self.corner_markers.markers]
        robot_ids = [m for _, m in self.robot_markers.ids]
        for key, ids in (('corner_markers.markers', corner_ids), ('robot_markers.ids', robot_ids)):
            for mid in ids:
                if mid >= n:
                    raise ValueError(f'{key}: marker id {mid} is out of range: {self.dictionary} '
                                     f'holds ids [0, {n - 1}]')
        both = sorted(set(corner_ids) & set(robot_ids))
        if both:
            raise ValueError(f'robot_markers.ids: marker ids {both} are also corner markers')

    @property
    def robot_numbers(self) -> tuple[int, ...]:
        """Robot numbers in ascending order (the order of PoseArray entries)."""
        return tuple(r for r, _ in self.robot_markers.ids)


def with_robots(cfg: TrackerConfig, ids: Mapping[int, int]) -> TrackerConfig:
    """Return ``cfg`` with the robot number -> marker id map replaced by ``ids``."""
    return replace(cfg, robot_markers=replace(cfg.robot_markers, ids=tuple(ids.items())))


# ---------------------------------------------------------------------------- YAML <-> dataclass

def _join(path: str, key: Any) -> str:
    return f'{path}.{key}' if path else str(key)


def _section(cls: type, data: Any, path: str, nested: Mapping[str, Any] | None = None) -> Any:
    """Build dataclass ``cls`` from mapping ``data``; errors name the key path ``a.b``."""
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise ValueError(f'{path or "top level"}: expected a mapping, got '
                         f'{type(data).__name__} {data!r}')
    names = [f.name for f in fields(cls)]
    unknown = [k for k in data if k not in names]
    if unknown:
        raise ValueError(f'{_join(path, unknown[0])}: unknown key; allowed keys: {names}')
    kwargs = {}
    for key, value in data.items():
        if nested and key in nested:
            value = nested[key](value, _join(path, key))
        kwargs[key] = value
    try:
        return cls(**kwargs)
    except ValueError as exc:
        msg = str(exc)
        head = msg.split(' ', 1)[0]
        key = head.split('=', 1)[0] if '=' in head else head.rstrip(':')
        if key in names:
            raise ValueError(f'{_join(path, key)}: {msg}') from None
        raise ValueError(f'{path}: {msg}' if path else msg) from None
    except TypeError as exc:
        raise ValueError(f'{path or "top level"}: {exc}') from None


def _corner_list(value: Any, path: str) -> tuple[CornerMarker, ...]:
    if not isinstance(value, (list, tuple)):
        raise ValueError(f'{path}: expected a list of {{id, x, y, yaw_deg}}, got {value!r}')
    return tuple(_section(CornerMarker, v, f'{path}[{i}]') for i, v in enumerate(value))


def _robot_map(value: Any, path: str) -> tuple[tuple[int, int], ...]:
    if not isinstance(value, Mapping):
        raise ValueError(f'{path}: expected a mapping robot number -> marker id, got {value!r}')
    out = []
    for r, m in value.items():
        for what, v in (('robot number', r), ('marker id', m)):
            if not isinstance(v, int) or isinstance(v, bool) or v < 0:
                raise ValueError(f'{path}.{r}: {what} {v!r} is not a non-negative integer')
        out.append((r, m))
    return tuple(out)


def config_from_dict(data: Mapping[str, Any] | None, source: str = '') -> TrackerConfig:
    """Build a TrackerConfig from the nested mapping of the YAML file (missing keys = defaults).

    Raises:
        ValueError: naming ``source`` (the file) and the offending key, e.g.
            ``arena.yaml: tracking.max_speed_mps: max_speed_mps=-1 is out of range: ...``.
    """
    try:
        return _section(TrackerConfig, data, '', nested={
            'arena': lambda v, p: _section(ArenaParams, v, p),
            'corner_markers': lambda v, p: _section(
                CornerMarkers, v, p, nested={'markers': _corner_list}),
            'robot_markers': lambda v, p: _section(RobotMarkers, v, p, nested={'ids': _robot_map}),
            'camera': lambda v, p: _section(CameraParams, v, p),
            'detection': lambda v, p: _section(DetectionParams, v, p),
            'tracking': lambda v, p: _section(TrackingParams, v, p),
        })
    except ValueError as exc:
        if source:
            raise ValueError(f'{source}: {exc}') from None
        raise


def config_to_dict(cfg: TrackerConfig) -> dict[str, Any]:
    """The nested mapping that ``config_from_dict`` reads back to ``cfg``."""
    def plain(obj: Any) -> dict[str, Any]:
        return {f.name: getattr(obj, f.name) for f in fields(obj)}
    return {
        'dictionary': cfg.dictionary,
        'arena': plain(cfg.arena),
        'corner_markers': {
            'size_m': cfg.corner_markers.size_m,
            'min_visible': cfg.corner_markers.min_visible,
            'markers': [plain(m) for m in cfg.corner_markers.markers],
        },
        'robot_markers': {
            'size_m': cfg.robot_markers.size_m,
            'height_m': cfg.robot_markers.height_m,
            'yaw_offset_deg': cfg.robot_markers.yaw_offset_deg,
            'ids': {r: m for r, m in cfg.robot_markers.ids},
        },
        'camera': plain(cfg.camera),
        'detection': plain(cfg.detection),
        'tracking': plain(cfg.tracking),
    }


def load_config(path: str | Path | None = None) -> TrackerConfig:
    """Read a tracker config YAML.

    ``None`` reads the packaged ``config/arena.yaml`` (or, if it is not to be found, returns
    ``TrackerConfig()``, whose defaults equal that file).

    Raises:
        FileNotFoundError: when the file does not exist.
        ValueError: naming the file and the key for any bad entry.
    """
    if path is None:
        found = default_config_path()
        if found is None:
            return TrackerConfig()
        path = found
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f'tracker config {str(p)!r} does not exist')
    try:
        data = yaml.safe_load(p.read_text())
    except yaml.YAMLError as exc:
        raise ValueError(f'{p}: not valid YAML: {exc}') from None
    return config_from_dict(data, source=str(p))


def save_config(cfg: TrackerConfig, path: str | Path) -> None:
    """Write ``cfg`` as YAML that ``load_config`` reads back."""
    Path(path).write_text(yaml.safe_dump(config_to_dict(cfg), sort_keys=False))
