"""Speed (and accuracy) of the overhead tracker on synthetic 1080p frames, on one core.

    PYTHONPATH=src/swarm_tracker .venv/bin/python benchmarks/bench_tracker.py [--frames 60]
    PYTHONPATH=src/swarm_tracker .venv/bin/python benchmarks/bench_tracker.py --nuisances \
        [--runs 6 --frames 10]

``--nuisances``: detection rate and position error per nuisance on webcam-like frames
(``swarm_tracker.testing.webcam``, written independently of the simulator's renderer), for
the detection settings before issue #21 and the current ones; the table of docs/tracking.md.
Each condition changes one thing from a mild base (lens blur 0.5 px, read/shot noise at the
renderer's defaults, no JPEG, robots at rest), except the last row, which has all of them;
5 robots, ``--runs`` runs (random start poses, a fresh tracker each) of ``--frames`` frames at
30 fps; the robots drive at 5 cm/s in the motion rows (motion blur over the exposure given
there) and stand still elsewhere. "found" = reads within 50 mm of the truth over all
robot-frames; "wrong" = reads farther off (misread ids); "published" = robot-frames with a
fresh reported pose (the first frame of a run is never published: tracks are confirmed by a
second read).

``--ablation``: the last (all-nuisance) condition with one setting changed at a time: the
measured effect of each detection setting (docs/tracking.md).

Default mode:

Frames are rendered first (not timed) by ``swarm_tracker.core.render.SyntheticCamera`` with
its default settings (1920 x 1080 BGR, focal 1350 px from 1.6 m, tilt 6 deg, roll 3 deg, blur
sigma 0.8 px, noise sigma 3, vignette 0.25, light gradient 0.2), robots driving at 0.05 m/s
and the camera at 30 fps. Then ``ArenaTracker.process`` (grey conversion, detection,
homography, poses, continuity) is timed per frame with ``cv2.setNumThreads(1)``, for each
search mode:

- full: the whole frame searched every frame;
- roi: windows around known robots, a full-frame search every 15 frames (the default).

Prints one table row per (robots, mode): ms per frame (mean, p95, max), frames per second
(1000 / mean), the same from the thread's CPU time (what the frame costs when the machine is
shared: wall-clock times grow with other load, CPU times much less), detection rate and
position error against the ground truth.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
import os
import platform
import time

import cv2
import numpy as np

from swarm_tracker.core.config import TrackerConfig, with_robots
from swarm_tracker.core.pipeline import ArenaTracker
from swarm_tracker.core.render import move_poses, random_poses, RenderSettings, SyntheticCamera

FREE_IDS = [i for i in range(4, 50)]   # DICT_4X4_50 ids not used by the corner markers

MILD = dict(lens_blur_px=0.5, jpeg_quality=0, exposure_s=0.0)
WRONG_MM = 50.0      # a read farther than this from the truth is a misread id
STRONG_NOISE = dict(shot_noise=0.06, read_noise=0.012)
# (name, webcam settings, robot speed m/s, intrinsics: 'calib' | 'focal' | 'none')
NUISANCES = [
    ('mild base (lens blur 0.5 px)', MILD, 0.0, 'calib'),
    ('noise x3', {**MILD, **STRONG_NOISE}, 0.0, 'calib'),
    ('JPEG q40', {**MILD, 'jpeg_quality': 40}, 0.0, 'calib'),
    ('motion blur 5 cm/s x 1/30 s', {**MILD, 'exposure_s': 1 / 30}, 0.05, 'calib'),
    ('motion blur 5 cm/s x 1/10 s', {**MILD, 'exposure_s': 1 / 10}, 0.05, 'calib'),
    ('lens blur 1.0 px', {**MILD, 'lens_blur_px': 1.0}, 0.0, 'calib'),
    ('lens blur 1.5 px', {**MILD, 'lens_blur_px': 1.5}, 0.0, 'calib'),
    ('lens blur 2.0 px', {**MILD, 'lens_blur_px': 2.0}, 0.0, 'calib'),
    ('tilt 12 deg', {**MILD, 'tilt_deg': 12.0}, 0.0, 'calib'),
    ('only focal_px', MILD, 0.0, 'focal'),
    ('no intrinsics', MILD, 0.0, 'none'),
    ('all: noise x2, q40, motion 1/30 s, blur 1.5', dict(lens_blur_px=1.5, jpeg_quality=40,
                                                        shot_noise=0.04, read_noise=0.008,
                                                        exposure_s=1 / 30),
     0.05, 'calib'),
]


def before_settings(cfg: TrackerConfig) -> TrackerConfig:
    """The detection and tracking settings before issue #21 (kept for the comparison)."""
    return replace(cfg, detection=replace(cfg.detection, linear_gamma=1.0,
                                          roster_dictionary=False, error_correction_rate=0.6,
                                          second_pass=False, full_search_period_s=0.5),
                   tracking=replace(cfg.tracking, confirm_frames=1))


def ablations(cfg: TrackerConfig) -> list[tuple[str, TrackerConfig]]:
    """The current settings with one thing changed at a time (``--ablation``)."""
    d = cfg.detection
    return [
        ('current settings', cfg),
        ('linear_gamma 1 (tone curve not undone)', replace(cfg, detection=replace(
            d, linear_gamma=1.0))),
        ('full DICT_4X4_50, error_correction_rate 1 (1 bit)', replace(cfg, detection=replace(
            d, roster_dictionary=False))),
        ('full DICT_4X4_50, error_correction_rate 0.6 (0 bits)', replace(
            cfg, detection=replace(d, roster_dictionary=False, error_correction_rate=0.6))),
        ('roster dictionary, error_correction_rate 0.5 (1 bit)', replace(
            cfg, detection=replace(d, error_correction_rate=0.5))),
        ('no second pass', replace(cfg, detection=replace(d, second_pass=False))),
        ('second pass upscale 2', replace(cfg, detection=replace(d, second_pass_upscale=2))),
        ('threshold windows 3..23 (OpenCV default)', replace(cfg, detection=replace(
            d, adaptive_win_min=3, adaptive_win_max=23, adaptive_win_step=10))),
        ('corner refinement subpix', replace(cfg, detection=replace(
            d, corner_refinement='subpix'))),
        ('corner refinement none', replace(cfg, detection=replace(d, corner_refinement='none'))),
        ('confirm_frames 1', replace(cfg, tracking=replace(cfg.tracking, confirm_frames=1))),
        ('settings before #21', before_settings(cfg)),
    ]


def _row(name: str, label: str, n: int, score) -> str:
    found, wrong, published, err, ms = score
    em = f'{np.mean(err):.2f}' if err else 'nan'
    ex = f'{np.max(err):.2f}' if err else 'nan'
    return (f'| {name} | {label} | {found / n:.3f} | {wrong} | {published / n:.3f} | {em} | '
            f'{ex} | {np.mean(ms):.1f} |')


def ablation(frames: int, seed: int, runs: int) -> None:
    from swarm_tracker.core.calibration import CameraCalibration
    from swarm_tracker.testing.webcam import drive, score, WebcamRenderer, WebcamSettings
    cfg = TrackerConfig()
    name, kw, speed, _ = NUISANCES[-1]
    cam = WebcamRenderer(cfg, WebcamSettings(**kw))
    rng = np.random.default_rng(seed)
    seqs = [drive(cam, frames, 30.0, speed, rng) for _ in range(runs)]
    calib = CameraCalibration(*cam.camera_info())
    head = ('frames', 'settings', 'found', 'wrong', 'published', 'err mm mean', 'err mm max',
            'ms / frame')
    print('| ' + ' | '.join(head) + ' |')
    print('|' + '|'.join('---' for _ in head) + '|')
    for label, c in ablations(cfg):
        print(_row(name, label, runs * frames * len(c.robot_numbers),
                   score(lambda: ArenaTracker(c, calib), seqs, WRONG_MM)), flush=True)


def nuisances(frames: int, seed: int, runs: int) -> None:
    from swarm_tracker.core.calibration import CameraCalibration
    from swarm_tracker.core.config import CameraParams
    from swarm_tracker.testing.webcam import drive, score, WebcamRenderer, WebcamSettings
    cfg = TrackerConfig()
    head = ('nuisance', 'settings', 'found', 'wrong', 'published', 'err mm mean',
            'err mm max', 'ms / frame')
    print('| ' + ' | '.join(head) + ' |')
    print('|' + '|'.join('---' for _ in head) + '|')
    for k, (name, kw, speed, intr) in enumerate(NUISANCES):
        cam = WebcamRenderer(cfg, WebcamSettings(**kw))
        rng = np.random.default_rng(seed + k)
        seqs = [drive(cam, frames, 30.0, speed, rng) for _ in range(runs)]
        K, D, size = cam.camera_info()
        calib = CameraCalibration(K, D, size) if intr == 'calib' else None
        for label, c in (('before', before_settings(cfg)), ('after', cfg)):
            if intr == 'focal':
                c = replace(c, camera=CameraParams(focal_px=float(K[0, 0])))
            n = runs * frames * len(c.robot_numbers)
            print(_row(name, label, n, score(lambda: ArenaTracker(c, calib), seqs, WRONG_MM)),
                  flush=True)


def machine() -> str:
    cpu = platform.processor() or 'unknown cpu'
    try:
        with open('/proc/cpuinfo') as fh:
            for line in fh:
                if line.startswith('model name'):
                    cpu = line.split(':', 1)[1].strip()
                    break
    except OSError:
        pass
    load = os.getloadavg()[0] if hasattr(os, 'getloadavg') else float('nan')
    return (f'{cpu}, {os.cpu_count()} cores (load avg {load:.2f}), {platform.system()} '
            f'{platform.release()}, Python {platform.python_version()}, OpenCV {cv2.__version__},'
            f' numpy {np.__version__}; cv2.setNumThreads(1)')


def config_for(n: int) -> TrackerConfig:
    base = TrackerConfig()
    if n <= len(base.robot_markers.ids):
        return with_robots(base, dict(base.robot_markers.ids[:n]))
    return with_robots(base, {r + 1: FREE_IDS[r] for r in range(n)})


def run(n_robots: int, frames: int, seed: int) -> list[dict]:
    cfg = config_for(n_robots)
    cam = SyntheticCamera(cfg, RenderSettings())
    rng = np.random.default_rng(seed)
    poses = random_poses(n_robots, rng, min_separation_m=0.06)
    seq, truth = [], []
    for _ in range(frames):
        seq.append(cam.render(poses, rng))
        truth.append(poses.copy())
        poses = move_poses(poses, 1 / 30, 0.05, rng)
    rows = []
    for mode in ('full', 'roi'):
        c = replace(cfg, detection=replace(cfg.detection, roi_tracking=(mode == 'roi')))
        trk = ArenaTracker(c, cam.calibration)
        ms, cpu, found, err = [], [], 0, []
        for k, (img, tru) in enumerate(zip(seq, truth)):
            t0, c0 = time.perf_counter(), time.thread_time()
            res = trk.process(img, k / 30)
            ms.append((time.perf_counter() - t0) * 1000)
            cpu.append((time.thread_time() - c0) * 1000)
            for i, r in enumerate(c.robot_numbers):
                m = res.measurements.get(r)
                if m is not None:
                    found += 1
                    err.append(np.hypot(m.x - tru[i, 0], m.y - tru[i, 1]) * 1000)
        ms = np.array(ms)
        rows.append(dict(robots=n_robots, mode=mode, mean=ms.mean(), p95=np.percentile(ms, 95),
                         max=ms.max(), fps=1000 / ms.mean(), cpu=np.mean(cpu),
                         cpu_fps=1000 / np.mean(cpu),
                         det=found / (frames * n_robots),
                         err_mean=np.mean(err), err_max=np.max(err)))
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--frames', type=int, default=None,
                    help='frames per run (default 60; with --nuisances 10)')
    ap.add_argument('--seed', type=int, default=2024)
    ap.add_argument('--nuisances', action='store_true',
                    help='detection and error per nuisance on webcam-like frames')
    ap.add_argument('--ablation', action='store_true',
                    help='the hardest webcam condition with one setting changed at a time')
    ap.add_argument('--runs', type=int, default=6,
                    help='--nuisances: runs (random start poses) of --frames frames each')
    args = ap.parse_args()
    cv2.setNumThreads(1)
    print(f'machine: {machine()}')
    if args.nuisances or args.ablation:
        args.frames = args.frames or 10
        print(f'{args.runs} runs x {args.frames} frames x 5 robots per condition, 1920x1080 '
              f'grey webcam frames at 30 fps, seed {args.seed}')
        print()
        (nuisances if args.nuisances else ablation)(args.frames, args.seed, args.runs)
        return
    args.frames = args.frames or 60
    print(f'{args.frames} frames per run, 1920x1080 BGR input, seed {args.seed}')
    print()
    head = ('robots', 'mode', 'ms mean', 'ms p95', 'ms max', 'fps', 'cpu ms mean', 'fps (cpu)',
            'detected', 'err mm mean', 'err mm max')
    print('| ' + ' | '.join(head) + ' |')
    print('|' + '|'.join('---' for _ in head) + '|')
    for n in (5, 25):
        for r in run(n, args.frames, args.seed + n):
            print(f"| {r['robots']} | {r['mode']} | {r['mean']:.1f} | {r['p95']:.1f} | "
                  f"{r['max']:.1f} | {r['fps']:.0f} | {r['cpu']:.1f} | {r['cpu_fps']:.0f} | "
                  f"{r['det']:.3f} | {r['err_mean']:.2f} | "
                  f"{r['err_max']:.2f} |")


if __name__ == '__main__':
    main()
