"""``swarm-analysis track``: a synthetic video in, the real data's CSV columns out."""

import csv
import math

import cv2
import numpy as np
import pytest

from swarm_analysis.cli import main
from swarm_tracker.core.calibration import save_calibration
from swarm_tracker.core.render import move_poses, random_poses

REAL_HEADER = ['', 'Timestamp', 'ROV Number', 'Marker ID', 'X Meter', 'Y Meter']


def test_track_video_to_csv(gray_camera, rng, tmp_path, capsys):
    video = tmp_path / 'run.avi'
    fps = 20.0
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*'FFV1'), fps, (1920, 1080))
    poses = random_poses(5, rng, min_separation_m=0.06)
    truth = []
    for _ in range(6):
        writer.write(cv2.cvtColor(gray_camera.render(poses, rng), cv2.COLOR_GRAY2BGR))
        truth.append(poses.copy())
        poses = move_poses(poses, 1 / fps, 0.05, rng)
    writer.release()
    cal = tmp_path / 'cam.yaml'
    save_calibration(gray_camera.calibration, cal)
    out = tmp_path / 'out' / 'poses.csv'
    assert main(['track', '--video', str(video), '--out', str(out), '--calibration', str(cal),
                 '--quiet', '--extra']) == 0
    with out.open() as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == REAL_HEADER + ['Yaw Rad', 'Tile Column', 'Tile Row']
    body = rows[1:]
    # the first frame's reads are tentative (confirm_frames 2): rows from the second frame on
    assert len(body) == 5 * 5
    marker_of = {1: 10, 2: 11, 3: 6, 4: 39, 5: 14}
    for i, row in enumerate(body):
        frame, robot = i // 5 + 1, int(row[2])
        assert int(row[0]) == i and float(row[1]) == pytest.approx(frame / fps)
        assert robot == i % 5 + 1 and int(row[3]) == marker_of[robot]
        x, y, _ = truth[frame][robot - 1]
        assert math.hypot(float(row[4]) - x, float(row[5]) - y) < 2e-3
        assert (int(row[7]), int(row[8])) == (math.floor(x / 0.2), 4 - math.floor(y / 0.2))
    assert '6 frames, 25 rows' in capsys.readouterr().err


def test_track_reads_back_with_pandas_like_the_real_data(gray_camera, rng, tmp_path):
    import pandas as pd
    video = tmp_path / 'run.avi'
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*'FFV1'), 17.0, (1920, 1080))
    frame = gray_camera.render(random_poses(5, rng), rng)
    for _ in range(2):
        writer.write(cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR))
    writer.release()
    out = tmp_path / 'poses.csv'
    assert main(['track', '--video', str(video), '--out', str(out), '--quiet',
                 '--max-frames', '2']) == 0          # the second frame confirms the tracks
    ours = pd.read_csv(out, index_col=0)
    assert list(ours.columns) == REAL_HEADER[1:] and len(ours) == 5
    assert np.all((ours['X Meter'] > 0) & (ours['X Meter'] < 1))


def test_track_errors_are_reported(tmp_path, capsys):
    assert main(['track', '--video', str(tmp_path / 'no.avi'), '--out',
                 str(tmp_path / 'o.csv')]) == 2
    assert 'no.avi' in capsys.readouterr().err
    bad = tmp_path / 'bad.yaml'
    bad.write_text('tracking: {max_speed_mps: -2}\n')
    video = tmp_path / 'v.avi'
    w = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*'FFV1'), 10.0, (64, 48))
    w.write(np.zeros((48, 64, 3), np.uint8))
    w.release()
    assert main(['track', '--video', str(video), '--config', str(bad), '--out',
                 str(tmp_path / 'o.csv')]) == 2
    assert 'tracking.max_speed_mps' in capsys.readouterr().err
