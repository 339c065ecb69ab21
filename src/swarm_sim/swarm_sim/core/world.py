"""One trial of N robots: the simulator contract of the ROS sim node (STYLE.md 3).

``World(config).reset(seed, trial=0) -> Observation`` and
``World.step(commands, dt=None) -> Observation`` with ``commands`` an array ``(n, 2)`` of
``(v m/s, omega rad/s)`` per robot, held for ``dt`` s. The World and the batch engine call the
same functions (``kinematics.drive``, ``tof.read_tof``, the sensor registry) and draw a trial's
pattern, start poses and motor offsets with ``trial_setup``, so World trial j of seed s starts
exactly as trial j of seed s in a batch.

The seed layout is ``swarm_robot.core.rng``'s (``child_seed(s, j, PATTERN)`` pattern, ``POSES``
start poses, ``MOTORS`` motor offsets; per robot i ``child_seed(s, j, WALK, i)`` and so on);
``robot_generators`` builds a kind's Generators for the trials and robots of a batch.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from swarm_robot.core.params import DT, FAULTS, N_ROBOTS, ParamSpec, Validated
from swarm_robot.core.rng import (
    child_seed,
    MOTORS,
    PATTERN,
    PATTERN_AFTER,
    POSES,
    SENSOR,
    Streams,
    TOF,
)
from swarm_sim.core import sensors as sensor_models
from swarm_sim.core.arena import ArenaParams, load_world, random_pattern, tile_index
from swarm_sim.core.kinematics import (
    Bodies,
    BodyParams,
    draw_motor_offsets,
    draw_start_poses,
    drive,
    PairCandidates,
    wrap_angle,
)
from swarm_sim.core.tof import read_tof, ToFParams


@dataclass(frozen=True)
class WorldConfig(Validated):
    """Everything about the simulated world of one trial (not the robots' algorithm).

    Beyond the paper (batch engine): ``faulty`` robots (robots 0..faulty-1 of every trial) have
    the fault ``fault``: a sensor stuck at 0 or 1, a silent radio, a liar that broadcasts the
    opposite of its observation, or a fixed opinion 0 or 1; their own decisions do not count
    in the trial's metrics. ``fill_after`` (with ``t_change_s``): the surface changes at
    ``t_change_s``, tiles switched on or off at random until ``round(fill_after * tiles)``
    vibrate (``change_pattern``).
    """

    n_robots: int = 5
    arena: ArenaParams = field(default_factory=ArenaParams)
    body: BodyParams = field(default_factory=BodyParams)
    tof: ToFParams = field(default_factory=ToFParams)
    fill: float = 0.48
    pattern_file: str | None = None
    sensor: str = 'ideal'
    dt: float = 0.05
    pair_skin_m: float = 0.03
    faulty: int = 0
    fault: str = 'stuck0'
    fill_after: float | None = None
    t_change_s: float = 600.0

    PARTS: ClassVar[tuple[str, ...]] = ('arena', 'body', 'tof')
    SPECS: ClassVar[dict[str, ParamSpec]] = {
        'n_robots': N_ROBOTS,
        'fill': ParamSpec('float', 0.0, 1.0, description='fraction of vibrating tiles f '
                          '(rounded to whole tiles)'),
        'pattern_file': ParamSpec('str', optional=True, description='world.txt pattern file '
                                  'instead of a random pattern'),
        'sensor': ParamSpec('choice', choices=tuple(sorted(sensor_models.SENSOR_MODELS)),
                            description='sensor model of the observations (swarm_sim.core.'
                            'sensors)'),
        'dt': DT,
        'pair_skin_m': ParamSpec('float', 0.0, 1.0, lo_open=True, description='skin of the '
                                 'contact pair list (Verlet list), m'),
        'faulty': ParamSpec('int', 0, 250, description='faulty robots in every trial (robots '
                            '0..faulty-1; batch engine)'),
        'fault': ParamSpec('choice', choices=FAULTS, description="the faulty robots' fault: "
                           'sensor stuck at 0 / 1, silent radio, liar (broadcasts 1 - O), '
                           'fixed opinion 0 / 1'),
        'fill_after': ParamSpec('float', 0.0, 1.0, optional=True, description='changing '
                                'surface: fill ratio from t_change_s on (None = fixed surface; '
                                'batch engine)'),
        't_change_s': ParamSpec('float', 0.0, 1e7, description='changing surface: time of the '
                                'change, s'),
    }

    def _check_together(self) -> None:
        if self.faulty > self.n_robots:
            raise ValueError(f'faulty={self.faulty} is out of range: must be in [0, n_robots='
                             f'{self.n_robots}]')

    @classmethod
    def spec(cls, name: str) -> ParamSpec:
        """``sensor``: one of the sensor models registered now (the registry can grow)."""
        if name == 'sensor':
            return cls.SPECS[name]._replace(choices=tuple(sorted(sensor_models.SENSOR_MODELS)))
        return cls.SPECS[name]


@dataclass(frozen=True)
class TrialSetup:
    """What a trial starts from: pattern ``(tiles, tiles)`` [row, col] and robot arrays."""

    pattern: np.ndarray
    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray
    r_v: np.ndarray
    r_a: np.ndarray


def _rng(seed: int, trial: int, kind: int, *more: int) -> np.random.Generator:
    return np.random.default_rng(child_seed(seed, trial, kind, *more))


def trial_setup(seed: int, trial: int, cfg: WorldConfig, pattern=None) -> TrialSetup:
    """Pattern, start poses and motor offsets of trial ``trial`` of ``seed``.

    The pattern comes from ``pattern`` if given, else from ``cfg.pattern_file``, else is drawn
    with ``round(fill * tiles)`` vibrating tiles. Each part has its own child seed, so a fixed
    pattern does not change the poses.
    """
    if pattern is None:
        if cfg.pattern_file is not None:
            pattern = load_world(cfg.pattern_file, cfg.arena)
        else:
            pattern = random_pattern(cfg.fill, _rng(seed, trial, PATTERN), cfg.arena)
    pattern = np.asarray(pattern, dtype=bool)
    k = cfg.arena.tiles_per_side
    if pattern.shape != (k, k):
        raise ValueError(f'pattern of shape {pattern.shape} does not fit a {k} x {k} arena')
    x, y, h = draw_start_poses(_rng(seed, trial, POSES), cfg.n_robots, cfg.arena, cfg.body)
    r_v, r_a = draw_motor_offsets(_rng(seed, trial, MOTORS), cfg.n_robots, cfg.body)
    return TrialSetup(pattern, x, y, h, r_v, r_a)


def change_pattern(before: np.ndarray, fill_after: float, rng: np.random.Generator,
                   arena: ArenaParams) -> np.ndarray:
    """The surface after a change: ``before`` with still tiles switched on (or vibrating ones
    off), chosen uniformly from ``rng``, until ``round(fill_after * tiles)`` vibrate."""
    flat = np.asarray(before, dtype=bool).ravel().copy()
    k = int(round(fill_after * flat.size))
    on = int(flat.sum())
    if k > on:
        off = np.flatnonzero(~flat)
        flat[off[rng.permutation(off.size)[:k - on]]] = True
    elif k < on:
        ones = np.flatnonzero(flat)
        flat[ones[rng.permutation(ones.size)[:on - k]]] = False
    return flat.reshape(arena.tiles_per_side, arena.tiles_per_side)


def pattern_after(seed: int, trial: int, cfg: WorldConfig, before: np.ndarray) -> np.ndarray:
    """Trial ``trial``'s surface after its change (``cfg.fill_after``), from ``before``."""
    return change_pattern(before, cfg.fill_after, _rng(seed, trial, PATTERN_AFTER), cfg.arena)


def robot_generators(seed: int, trials, kind: int, n_robots: int) -> list:
    """Generators ``child_seed(seed, j, kind, i)`` for every trial j (in order) and robot i."""
    return [_rng(seed, int(j), kind, i) for j in np.atleast_1d(trials) for i in range(n_robots)]


def robot_streams(seed: int, trials, kind: int, n_robots: int) -> Streams:
    """``Streams`` over ``robot_generators`` (row = trial position * n_robots + robot)."""
    return Streams(robot_generators(seed, trials, kind, n_robots))


@dataclass(frozen=True)
class Observation:
    """What the world shows after a reset or step; arrays over robots.

    ``heading`` is wrapped to [-pi, pi); ``tof_mm`` (n, 3) in the order (0, +25, -25) deg, inf
    when nothing is in range; ``tile_col``/``tile_row`` the tile under each centre (world.txt
    convention); ``on_vibrating`` whether that tile vibrates; ``blocked`` robots whose
    translation a contact undid in the last step.
    """

    time: float
    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray
    tof_mm: np.ndarray
    tile_col: np.ndarray
    tile_row: np.ndarray
    on_vibrating: np.ndarray
    blocked: np.ndarray


class World:
    """One trial of ``config.n_robots`` robots (see module docstring)."""

    def __init__(self, config: WorldConfig = WorldConfig(), sensor_kwargs: dict | None = None):
        self.config = config
        kwargs = dict(sensor_kwargs or {})
        kwargs.setdefault('arena', config.arena)
        self.sensor = sensor_models.make_sensor(config.sensor, **kwargs)
        self.bodies: Bodies | None = None
        self.pattern: np.ndarray | None = None
        self.pattern_after: np.ndarray | None = None   # a changing surface's (fill_after)
        self.time = 0.0
        self.seed: int | None = None
        self.trial = 0
        self._blocked = np.zeros(config.n_robots, dtype=bool)

    def reset(self, seed: int, trial: int = 0, pattern=None) -> Observation:
        """Start trial ``trial`` of ``seed`` (pattern as in ``trial_setup``)."""
        cfg = self.config
        setup = trial_setup(seed, trial, cfg, pattern)
        self.seed, self.trial = int(seed), int(trial)
        self.pattern = setup.pattern
        self.bodies = Bodies.new(1, cfg.n_robots, setup.x, setup.y, setup.heading, setup.r_v,
                                 setup.r_a, cfg.body)
        self.pairs = PairCandidates(1, cfg.n_robots, 2.0 * cfg.body.radius_m, cfg.pair_skin_m)
        self.sensor_streams = robot_streams(seed, [trial], SENSOR, cfg.n_robots)
        self.tof_streams = (robot_streams(seed, [trial], TOF, cfg.n_robots)
                            if cfg.tof.noise_sd_mm > 0 else None)
        self.time = 0.0
        self._blocked = np.zeros(cfg.n_robots, dtype=bool)
        self.pattern_after = (None if cfg.fill_after is None else
                              pattern_after(seed, trial, cfg, setup.pattern))
        self._change_surface()
        return self.observe()

    def _change_surface(self) -> None:
        """From ``t_change_s`` on the surface is ``pattern_after`` (as in the batch engine)."""
        if self.pattern_after is not None and self.time >= self.config.t_change_s - 1e-9:
            self.pattern = self.pattern_after

    def _require(self):
        if self.bodies is None:
            raise RuntimeError('call reset(seed) before step/observe/sense')

    def step(self, commands, dt: float | None = None) -> Observation:
        """Hold ``commands`` ((n, 2): v m/s, omega rad/s) for ``dt`` s, then observe."""
        self._require()
        cfg = self.config
        dt = cfg.dt if dt is None else float(dt)
        if not (0.0 < dt <= 1.0):
            raise ValueError(f'dt={dt} is out of range: must be in (0, 1] s')
        cmd = np.asarray(commands, dtype=float)
        if cmd.shape != (cfg.n_robots, 2) or not np.all(np.isfinite(cmd)):
            raise ValueError(f'commands of shape {cmd.shape} are not allowed: need finite '
                             f'values of shape ({cfg.n_robots}, 2)')
        b = self.bodies
        self.pairs.update(b.x, b.y)
        self._blocked = drive(b, cmd[:, 0], cmd[:, 1], dt, cfg.arena, cfg.body, self.pairs)
        self.time += dt
        self._change_surface()
        return self.observe()

    def tof(self) -> np.ndarray:
        """Full ToF readings (n, 3) in mm of the current poses."""
        self._require()
        cfg, b = self.config, self.bodies
        return read_tof(b.x, b.y, b.heading, 1, cfg.n_robots, cfg.arena, cfg.tof,
                        cfg.body.radius_m, streams=self.tof_streams)

    def observe(self) -> Observation:
        """The current observation (draws ToF noise when that is on)."""
        self._require()
        cfg, b = self.config, self.bodies
        col, row = tile_index(b.x, b.y, cfg.arena)
        return Observation(self.time, b.x.copy(), b.y.copy(), wrap_angle(b.heading), self.tof(),
                           col, row, self.pattern[row, col], self._blocked.copy())

    def sense(self, robots=None):
        """Sensor hook: ``(obs int8, energy)`` of the given robots (default all) at their pose.

        Uses the configured model from ``sensors.SENSOR_MODELS`` with the robots' own sensor
        streams (``child_seed(seed, trial, SENSOR, i)``), exactly as the batch engine does.
        """
        self._require()
        b = self.bodies
        rows = np.arange(b.n) if robots is None else np.asarray(robots, dtype=np.int64)
        xy = np.stack((b.x[rows], b.y[rows]), axis=1)
        return self.sensor.observe(xy, b.heading[rows], self.pattern, None, self.sensor_streams,
                                   rows)

    @property
    def poses(self) -> np.ndarray:
        """Current poses (n, 3): x, y, heading (wrapped)."""
        self._require()
        b = self.bodies
        return np.stack((b.x, b.y, wrap_angle(b.heading)), axis=1)
