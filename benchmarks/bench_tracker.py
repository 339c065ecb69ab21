"""Speed (and accuracy) of the overhead tracker on synthetic 1080p frames, on one core.

    PYTHONPATH=src/swarm_tracker .venv/bin/python benchmarks/bench_tracker.py [--frames 60]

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
    ap.add_argument('--frames', type=int, default=60)
    ap.add_argument('--seed', type=int, default=2024)
    args = ap.parse_args()
    cv2.setNumThreads(1)
    print(f'machine: {machine()}')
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
