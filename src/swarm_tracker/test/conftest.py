"""Fixtures of the swarm_tracker tests: the default config, a synthetic camera, ROS isolation.

ROS isolation: the repository's top-level conftest.py gives the whole run one random
ROS_DOMAIN_ID and localhost-only discovery. Run on their own (without it), these tests pick a
random ROS_DOMAIN_ID in [1, 101] and set ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, before any
test creates an rclpy context.
"""

import os

import numpy as np
import pytest

if 'ROS_DOMAIN_ID' not in os.environ:
    os.environ['ROS_DOMAIN_ID'] = str(1 + int.from_bytes(os.urandom(2), 'little') % 101)
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.pop('ROS_LOCALHOST_ONLY', None)

from swarm_tracker.core.config import TrackerConfig  # noqa: E402
from swarm_tracker.core.render import RenderSettings, SyntheticCamera  # noqa: E402

# The renderer settings the accuracy claims are made with (docs/tracking.md): 1920 x 1080 BGR,
# Gaussian blur sigma 1.0 px, Gaussian noise sigma 4 grey levels, vignetting 0.25, a 20 % light
# gradient, perspective (tilt 6 deg, roll 3 deg) and markers 35 mm above the floor.
ACCURACY_SETTINGS = RenderSettings(blur_sigma_px=1.0, noise_sigma=4.0, vignette=0.25,
                                   light_gradient=0.2, color=True)


@pytest.fixture(scope='session')
def cfg() -> TrackerConfig:
    return TrackerConfig()


@pytest.fixture(scope='session')
def accuracy_settings() -> RenderSettings:
    return ACCURACY_SETTINGS


@pytest.fixture(scope='session')
def camera(cfg) -> SyntheticCamera:
    return SyntheticCamera(cfg, ACCURACY_SETTINGS)


@pytest.fixture(scope='session')
def gray_camera(cfg) -> SyntheticCamera:
    return SyntheticCamera(cfg, RenderSettings(color=False))


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20240607)


@pytest.fixture
def ros_domain() -> int:
    return int(os.environ['ROS_DOMAIN_ID'])
