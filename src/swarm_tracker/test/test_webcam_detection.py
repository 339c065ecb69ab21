"""Detection and position error on webcam-like frames (swarm_tracker.testing.webcam).

Statistical tests with fixed seeds: 1080p frames with every nuisance at once (shot and read
noise at twice the renderer's default, JPEG quality 40, the robots driving at 5 cm/s with the
exposure equal to the 30 fps frame period, lens blur sigma 1.0 or 1.5 px in linear light, the
tone curve, tilt and lens distortion given by the camera's calibration). Asserted, per
condition, over 12 frames x 5 robots = 60 reads: at least 59 found (the target is >= 99 %
per robot; one miss in 60 is what a true rate of 99 % gives most often), position error
mean <= 2 mm and max <= 5 mm, no read more than 20 mm off (a wrong id). The settings before
issue #21 (tone curve not undone, full DICT_4X4_50 with error_correction_rate 0.6, no second
pass) found under half of them at these blurs (docs/tracking.md): asserted too, so that the
frames are shown to be hard.
"""

from dataclasses import replace

import numpy as np
import pytest

from swarm_tracker.core.calibration import (
    CameraCalibration,
    ERROR_FOCAL_ONLY_MM,
    ERROR_NO_INTRINSICS_MM,
)
from swarm_tracker.core.config import CameraParams
from swarm_tracker.core.pipeline import ArenaTracker
from swarm_tracker.testing.webcam import drive, score, WebcamRenderer, WebcamSettings

FPS = 30.0


def _before(cfg):
    """The detection settings the tracker had before issue #21."""
    return replace(cfg, detection=replace(cfg.detection, linear_gamma=1.0,
                                          roster_dictionary=False, error_correction_rate=0.6,
                                          second_pass=False, full_search_period_s=0.5),
                   tracking=replace(cfg.tracking, confirm_frames=1))


def _score(cfg, calib, seq, wrong_mm=20.0):
    found, wrong, _, err, _ = score(lambda: ArenaTracker(cfg, calib), [seq], wrong_mm)
    return found, wrong, np.array(err)


@pytest.mark.parametrize('blur', [1.0, 1.5])
def test_every_marker_found_with_all_nuisances(cfg, blur):
    settings = WebcamSettings(lens_blur_px=blur, jpeg_quality=40, shot_noise=0.04,
                              read_noise=0.008, exposure_s=1 / FPS)
    cam = WebcamRenderer(cfg, settings)
    seq = drive(cam, 12, FPS, 0.05, np.random.default_rng(int(blur * 10)))
    calib = CameraCalibration(*cam.camera_info())
    found, wrong, err = _score(cfg, calib, seq)
    assert wrong == 0
    assert found >= 59, f'{found} of 60 found'
    assert err.mean() <= 2.0 and err.max() <= 5.0
    old_found, _, _ = _score(_before(cfg), calib, seq)
    assert old_found < 30, f'before: {old_found} of 60'


def test_without_intrinsics_the_error_is_what_the_warning_says(cfg):
    cam = WebcamRenderer(cfg, WebcamSettings(jpeg_quality=85))
    rng = np.random.default_rng(3)
    seqs = [drive(cam, 2, 2.0, 0.05, rng) for _ in range(5)]     # 5 x 2 frames x 5 robots
    k, _, _ = cam.camera_info()

    def errors(c, calib):
        return np.array(score(lambda: ArenaTracker(c, calib), seqs, wrong_mm=100.0)[3])

    calibrated = errors(cfg, CameraCalibration(*cam.camera_info()))
    none = errors(cfg, None)
    focal = errors(replace(cfg, camera=CameraParams(focal_px=float(k[0, 0]))), None)
    assert calibrated.mean() <= 0.5
    # the warning's figures (benchmarks/bench_tracker.py --nuisances, 300 reads), to 30 %
    assert none.mean() == pytest.approx(ERROR_NO_INTRINSICS_MM[0], rel=0.3)
    assert focal.mean() == pytest.approx(ERROR_FOCAL_ONLY_MM[0], rel=0.3)
    assert none.max() <= 1.3 * ERROR_NO_INTRINSICS_MM[1]
