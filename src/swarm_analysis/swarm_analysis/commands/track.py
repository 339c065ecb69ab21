"""``swarm-analysis track``: robot poses from an overhead video, as the real data's CSV.

Example::

    swarm-analysis track --video run.mp4 --config arena.yaml --out poses.csv \\
        [--calibration camera.yaml] [--fps 30] [--max-frames N] [--extra]

Every frame goes through ``swarm_tracker.core.pipeline.ArenaTracker`` (the code camera_node
runs). One row per robot measured (and accepted by the continuity check) per frame, with the
columns of the real calibration runs (data/real-calibration/CAL_*.csv): an unnamed row index,
``Timestamp`` (s since the first frame: frame index / frame rate), ``ROV Number``, ``Marker ID``,
``X Meter``, ``Y Meter``. ``--extra`` appends ``Yaw Rad``, ``Tile Column``, ``Tile Row``. A
summary (frames, detection rate per robot, rejected jumps) goes to stderr.
"""

from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path
import sys

COLUMNS = ('', 'Timestamp', 'ROV Number', 'Marker ID', 'X Meter', 'Y Meter')
EXTRA_COLUMNS = ('Yaw Rad', 'Tile Column', 'Tile Row')


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register the sub-command."""
    p = subparsers.add_parser(
        'track', help='track the robots in an overhead video -> poses CSV',
        description='Detect the ArUco markers of an overhead arena video and write each '
                    "robot's position per frame in the real data's CSV columns "
                    '(docs/tracking.md).')
    p.add_argument('--video', required=True, metavar='FILE', help='video file to read')
    p.add_argument('--config', metavar='YAML', default=None,
                   help='arena/tracking config (default: the packaged config/arena.yaml)')
    p.add_argument('--out', required=True, metavar='CSV', help='poses CSV to write')
    p.add_argument('--calibration', metavar='FILE', default=None,
                   help='camera calibration (ROS camera_calibration YAML or OpenCV '
                        'FileStorage): undistortion and marker-height correction')
    p.add_argument('--fps', type=float, default=None,
                   help="frame rate for the timestamps (default: the video's own)")
    p.add_argument('--max-frames', type=int, default=None, metavar='N',
                   help='stop after N frames')
    p.add_argument('--extra', action='store_true',
                   help='also write Yaw Rad, Tile Column, Tile Row')
    p.add_argument('--quiet', action='store_true', help='no progress on stderr')
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Track the video; 0 on success."""
    import cv2

    from swarm_tracker.core.calibration import load_calibration
    from swarm_tracker.core.config import load_config
    from swarm_tracker.core.pipeline import ArenaTracker

    video = Path(args.video)
    if not video.is_file():
        raise FileNotFoundError(f'--video {str(video)!r} does not exist')
    if args.fps is not None and not (args.fps > 0 and math.isfinite(args.fps)):
        raise ValueError(f'--fps={args.fps} is out of range: must be > 0')
    if args.max_frames is not None and args.max_frames < 1:
        raise ValueError(f'--max-frames={args.max_frames} is out of range: must be >= 1')
    cfg = load_config(args.config)
    calib = load_calibration(args.calibration) if args.calibration else None
    cap = cv2.VideoCapture(str(video))
    if not cap.isOpened():
        raise ValueError(f'--video {str(video)!r}: OpenCV cannot open it')
    fps = args.fps or cap.get(cv2.CAP_PROP_FPS)
    if not (fps and fps > 0 and math.isfinite(fps)):
        cap.release()
        raise ValueError(f'--video {str(video)!r} reports no frame rate: give --fps')
    n_total = int(cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
    tracker = ArenaTracker(cfg, calib)
    robots = cfg.robot_numbers
    seen = dict.fromkeys(robots, 0)
    frames = no_homography = rows = 0
    out = Path(args.out)
    if out.parent and not out.parent.exists():
        out.parent.mkdir(parents=True)
    try:
        with out.open('w', newline='') as fh:
            w = csv.writer(fh)
            w.writerow(COLUMNS + (EXTRA_COLUMNS if args.extra else ()))
            while args.max_frames is None or frames < args.max_frames:
                ok, frame = cap.read()
                if not ok:
                    break
                t = frames / fps
                result = tracker.process(frame, t)
                frames += 1
                if result.homography is None:
                    no_homography += 1
                for p in result.poses:
                    if not p.detected:
                        continue
                    seen[p.robot] += 1
                    row = [rows, f'{t:.6f}', p.robot, p.marker_id, f'{p.x:.6f}', f'{p.y:.6f}']
                    if args.extra:
                        row += [f'{p.yaw:.6f}', p.column, p.row]
                    w.writerow(row)
                    rows += 1
                if not args.quiet and frames % 500 == 0:
                    total = f'/{n_total}' if n_total else ''
                    print(f'track: frame {frames}{total}', file=sys.stderr)
    finally:
        cap.release()
    rates = ', '.join(f'{r}: {seen[r] / frames:.3f}' if frames else f'{r}: nan'
                      for r in robots)
    print(f'track: {frames} frames, {rows} rows -> {out}; detection rate per robot {rates}; '
          f'rejected jumps {tracker.tracker.rejected_jumps}; frames without homography '
          f'{no_homography}', file=sys.stderr)
    if frames == 0:
        raise ValueError(f'--video {str(video)!r}: no frame could be read')
    return 0
