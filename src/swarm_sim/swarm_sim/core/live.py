"""The live simulator: one ``World`` stepped in time, with the sensor streams a robot node reads.

``sim_node`` is a thin ROS shell around ``LiveSim``: it hands in the latest wheel commands,
calls ``step`` once per physics step and publishes what the step returns. The physics, ToF and
tile geometry are the World's (the batch engine's functions); this module only adds what a
stream of sensor messages needs: raw accelerometer chunks at 350 Hz cut at a fixed period, and
which periodic outputs (ToF, poses) are due after a step.

Accelerometer models for the stream (``ACCEL_MODELS``):
- ``ideal``: clean samples that make the robot's own detector see exactly the tile under its
  centre: gravity on z, plus, on a vibrating tile, a sinusoid whose high-passed RMS is far above
  any threshold; no noise. With a paused robot (pause-sample-move) this is the paper's
  noise-free simulation, carried through the real detector.
- ``accelerometer``: ``sensors.AccelStream``, the model fitted to the real robots' energies
  (docs/sensor-model.md): noisy, and ambiguous near tile edges.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from swarm_robot.core import rng
from swarm_robot.core.params import SensingParams
from swarm_robot.core.rng import child_seed, Streams
from swarm_sim.core.arena import tile_index
from swarm_sim.core.sensors import AccelStream, STANDARD_GRAVITY
from swarm_sim.core.world import World, WorldConfig

ACCEL_MODELS = ('ideal', 'accelerometer')
IDEAL_HZ = 90.0          # frequency of the ideal vibration, Hz (below the 175 Hz Nyquist limit)
IDEAL_AMPLITUDE = 20.0   # its amplitude on z, m/s^2: high-passed RMS ~ 10 m/s^2 >> theta_E


@dataclass
class AccelChunkOut:
    """Raw samples of every robot for one chunk period: arrays (n_robots, k)."""

    t0: float
    rate_hz: float
    ax: np.ndarray
    ay: np.ndarray
    az: np.ndarray


@dataclass
class StepOut:
    """What is due after one step."""

    time: float
    tof_due: bool
    poses_due: bool
    accel: AccelChunkOut | None


class LiveSim:
    """A World plus its sensor streams, stepped at ``world.dt``.

    Args:
        config: the world (robots, arena, fill or pattern file, physics step dt).
        accel_model: 'ideal' or 'accelerometer' (see module docstring).
        accel_chunk_s: period of accelerometer chunks, s (a multiple of dt is best).
        tof_period_s: period of ToF readings, s.
        pose_period_s: period of ground-truth poses, s.
        sensing: the IMU rate (sensing.rate_hz) of the synthesised stream.
    """

    def __init__(self, config: WorldConfig, accel_model: str = 'ideal',
                 accel_chunk_s: float = 0.1, tof_period_s: float = 0.05,
                 pose_period_s: float = 0.1, sensing: SensingParams | None = None):
        if accel_model not in ACCEL_MODELS:
            raise ValueError(f'accel_model={accel_model!r} is not allowed: must be one of '
                             f'{", ".join(ACCEL_MODELS)}')
        for name, v in (('accel_chunk_s', accel_chunk_s), ('tof_period_s', tof_period_s),
                        ('pose_period_s', pose_period_s)):
            if not 0.0 < v <= 10.0:
                raise ValueError(f'{name}={v} is out of range: must be in (0, 10] s')
        self.config = config
        self.world = World(config)
        self.accel_model = accel_model
        self.sensing = SensingParams() if sensing is None else sensing
        self.accel_chunk_s = accel_chunk_s
        self.tof_period_s = tof_period_s
        self.pose_period_s = pose_period_s
        self._moving = np.zeros(config.n_robots, dtype=bool)

    def reset(self, seed: int):
        """Trial 0 of ``seed``: the batch engine's pattern, start poses and motor offsets."""
        obs = self.last_obs = self.world.reset(seed, 0)
        n = self.config.n_robots
        self.accel_streams = Streams([np.random.default_rng(child_seed(seed, 0, rng.SENSOR, i))
                                      for i in range(n)])
        self.accel = (AccelStream(n, sensing=self.sensing, arena=self.config.arena)
                      if self.accel_model == 'accelerometer' else None)
        self._phase = np.zeros(n)
        self._samples_done = 0          # samples of every robot synthesised so far
        self._next_tof = 0.0
        self._next_pose = 0.0
        self._next_chunk = self.accel_chunk_s
        return obs

    @property
    def time(self) -> float:
        return self.world.time

    def step(self, commands: np.ndarray) -> StepOut:
        """Hold ``commands`` (n, 2: v m/s, omega rad/s) for one dt; report what is due."""
        cmd = np.asarray(commands, dtype=float)
        self._moving = (np.abs(cmd[:, 0]) > 1e-9) | (np.abs(cmd[:, 1]) > 1e-9)
        self.last_obs = self.world.step(cmd)  # poses and ToF of the new state
        t = self.world.time
        eps = 1e-9
        tof_due = t + eps >= self._next_tof
        if tof_due:
            self._next_tof = t + self.tof_period_s
        poses_due = t + eps >= self._next_pose
        if poses_due:
            self._next_pose = t + self.pose_period_s
        chunk = None
        if t + eps >= self._next_chunk:
            chunk = self._accel_chunk(t)
            self._next_chunk = t + self.accel_chunk_s
        return StepOut(t, bool(tof_due), bool(poses_due), chunk)

    def _accel_chunk(self, t_end: float) -> AccelChunkOut | None:
        """Samples from the last one synthesised up to ``t_end``, at the robots' current poses."""
        rate = self.sensing.rate_hz
        upto = int(np.floor(t_end * rate + 1e-9))
        k = upto - self._samples_done
        if k <= 0:
            return None
        t0 = self._samples_done / rate
        self._samples_done = upto
        w = self.world
        n = self.config.n_robots
        rows = np.arange(n)
        if self.accel is not None:
            xy = np.stack((w.bodies.x, w.bodies.y), axis=1)
            ax, ay, az = self.accel.samples(xy, w.bodies.heading, w.pattern, None,
                                            self.accel_streams, rows, t0, k, self._moving)
        else:
            col, row = tile_index(w.bodies.x, w.bodies.y, self.config.arena)
            t = t0 + np.arange(k) / rate
            vib = w.pattern[row, col].astype(float)[:, None]
            az = STANDARD_GRAVITY + vib * IDEAL_AMPLITUDE * np.sin(2 * np.pi * IDEAL_HZ * t)
            ax = np.zeros((n, k))
            ay = np.zeros((n, k))
            az = np.broadcast_to(az, (n, k)).copy()
        return AccelChunkOut(t0, rate, ax, ay, az)


def warm_up() -> None:
    """Compile (or load from the cache) the kernels of a robot and of the live world."""
    from swarm_robot.core.robot import warm_up as warm_robot
    warm_robot()
    sim = LiveSim(WorldConfig(n_robots=2))
    sim.reset(0)
    for _ in range(3):
        sim.step(np.array([[0.05, 0.0], [0.0, 1.0]]))
    sim.world.tof()
