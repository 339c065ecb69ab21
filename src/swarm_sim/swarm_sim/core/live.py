"""The live simulator: one ``World`` stepped in time, with the sensor data a robot node reads.

``sim_node`` is a thin ROS shell around ``LiveSim``: it hands in the latest wheel commands,
calls ``step`` once per physics step and publishes what the step returns. The physics, ToF and
tile geometry are the World's (the batch engine's functions); this module adds what sensor
messages need:

- sample windows on request (``window``): a robot that starts a sampling pause asks for its
  window; the World's sensor model (``WorldConfig.sensor``: ideal, gamma or accelerometer)
  makes it at the robot's pose with the robot's own sensor stream, the same draws the batch
  engine makes when that robot senses (docs/batch-engine.md, "One step");
- for the radio bridge's virtual robots, a continuous accelerometer stream
  (``accel_model``): raw chunks at 350 Hz cut at a fixed period;
- which periodic outputs (ToF, poses) are due after a step.

``InProcessTrial`` steps a LiveSim and N ``swarm_robot.core.robot.Robot`` objects exactly as
the nodes of a lock-step trial step them, with the messages passed in process: the reference
the equality tests hold against the batch engine.

Accelerometer models of the continuous stream (``ACCEL_MODELS``):
- ``ideal``: clean samples that make the robot's own detector see exactly the tile under its
  centre: gravity on z, plus, on a vibrating tile, a sinusoid whose high-passed RMS is far above
  any threshold; no noise. With a paused robot (pause-sample-move) this is the paper's
  noise-free simulation, carried through the real detector.
- ``accelerometer``: ``sensors.AccelStream``, the model fitted to the real robots' energies
  (docs/sensor-model.md): noisy, and ambiguous near tile edges.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from swarm_robot.core import rng
from swarm_robot.core.metrics import correct_decision
from swarm_robot.core.params import SensingParams
from swarm_robot.core.rng import child_seed, Streams
from swarm_robot.core.robot import LinkParams, Robot
from swarm_sim.core.arena import tile_index
from swarm_sim.core.sensors import (
    AccelStream,
    ideal_az,
    uses_detector,
    Window,
)
from swarm_sim.core.world import World, WorldConfig

ACCEL_MODELS = ('ideal', 'accelerometer')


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
        if accel_model is not None and accel_model not in ACCEL_MODELS:
            raise ValueError(f'accel_model={accel_model!r} is not allowed: must be one of '
                             f'{", ".join(ACCEL_MODELS)}')
        for name, v in (('accel_chunk_s', accel_chunk_s), ('tof_period_s', tof_period_s),
                        ('pose_period_s', pose_period_s)):
            if not 0.0 < v <= 10.0:
                raise ValueError(f'{name}={v} is out of range: must be in (0, 10] s')
        self.config = config
        self.sensing = SensingParams() if sensing is None else sensing
        self.world = World(config, sensor_kwargs=(
            {'sensing': self.sensing} if uses_detector(config.sensor) else None))
        self.accel_model = accel_model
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
        # the ToF and poses of t = 0 are due at once (the sim publishes them with its first
        # clock); the next ones a period later
        self._next_tof = self.tof_period_s
        self._next_pose = self.pose_period_s
        self._next_chunk = self.accel_chunk_s
        return obs

    @property
    def time(self) -> float:
        return self.world.time

    def window(self, robot: int) -> Window:
        """The sample window of ``robot`` (0-based) at its current pose (one row)."""
        w = self.world
        b = w.bodies
        rows = np.array([robot], dtype=np.int64)
        xy = np.stack((b.x[rows], b.y[rows]), axis=1)
        return w.sensor.window(xy, b.heading[rows], w.pattern, None, w.sensor_streams, rows,
                               sensing=self.sensing)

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
        if self.accel_model is not None and t + eps >= self._next_chunk:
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
            az = ideal_az(vib, t)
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


def link_params(radio) -> LinkParams:
    """The robots' link model for a ``radio.RadioParams`` (a range limit is batch-only)."""
    return LinkParams(drop_prob=radio.drop_prob, ge_mean_good_s=radio.ge_mean_good_s,
                      ge_mean_bad_s=radio.ge_mean_bad_s, ge_loss_bad=radio.ge_loss_bad,
                      dup_prob=radio.dup_prob, range_m=radio.range_m)


class InProcessTrial:
    """A lock-step trial with its messages passed in process: one LiveSim, N Robots.

    Each step does what the nodes of a lock-step trial do (docs/live-trial.md, "Lock-step"):
    the sim makes the ToF of the poses now (sent as sensor_msgs/Range, float32 metres) and the
    sample windows asked for in the last step; every robot hears the opinions broadcast in the
    last step; when every robot is ready (``Robot.ready``) each steps; the sim then drives
    every body for dt with the commands. Stops after the step where every robot has decided,
    or at ``t_end``.

    Args:
        cfg: the robots' parameters; world: the WorldConfig; radio: a RadioParams (or None).
    """

    def __init__(self, cfg, world: WorldConfig, radio=None, t_end: float = 1200.0):
        self.cfg, self.world_cfg, self.t_end = cfg, world, float(t_end)
        self.sim = LiveSim(world, accel_model=None, sensing=cfg.sensing)
        self._link = None if radio is None else link_params(radio)

    def run(self, seed: int, trace: bool = True) -> dict:
        """Run trial 0 of ``seed``; returns ``robots`` (the Robot objects), ``t_stop`` and,
        with ``trace``, an array (steps + 1, robots, 7) as ``run_batch(trace=True)`` gives."""
        n = self.world_cfg.n_robots
        dt = self.world_cfg.dt
        sim = self.sim
        sim.reset(seed)
        wc = self.world_cfg
        robots = [Robot(i + 1, self.cfg, seed=seed, n_robots=n, link=self._link,
                        fault=wc.fault if i < wc.faulty else 'honest') for i in range(n)]
        honest = robots[wc.faulty:]       # the batch's stop rule: every honest robot decided,
        want = None                       # or on a changing surface holds the new answer
        if wc.fill_after is not None:
            want = int(correct_decision(sim.world.pattern_after.mean()))
        n_steps = int(math.ceil(self.t_end / dt - 1e-9))
        cmds = np.zeros((n, 2))
        requests: list = []
        outbox: list = []
        sent = {i + 1: 0 for i in range(n)}
        rows = []
        k = 0
        while True:
            now = k * dt
            tof = sim.last_obs.tof_mm / 1000.0
            for r, bot in zip(range(n), robots):
                for j in range(3):
                    rng_m = float(np.float32(tof[r, j])) if math.isfinite(tof[r, j]) else math.inf
                    bot.on_tof(j, rng_m, 1.0, now)
            for r, seq in requests:
                w = sim.window(r)
                robots[r].on_window(seq, w.ax[0], w.ay[0], w.az[0], float(w.energy[0]))
            requests = []
            for sid, op in outbox:
                for bot in robots:
                    bot.on_opinion(sid, op.seq, op.value, op.stamp)
            outbox = []
            for r, bot in enumerate(robots):
                if not bot.ready(now, sent):  # pragma: no cover - the protocol guarantees it
                    raise RuntimeError(f'robot {r + 1} is not ready at t={now}')
                res = bot.step(now, dt)
                cmds[r] = res.v, res.omega
                if res.opinion is not None:
                    outbox.append((r + 1, res.opinion))
                if res.sample_request is not None:
                    requests.append((r, res.sample_request.seq))
            for sid, op in outbox:
                sent[sid] = op.seq
            if trace:
                b = sim.world.bodies
                rows.append(np.stack([
                    [bot.state.alpha[0] for bot in robots], [bot.state.beta[0] for bot in robots],
                    [bot.state.d_f[0] for bot in robots],
                    [bot.state.decision_time[0] for bot in robots], b.x, b.y, b.heading],
                    axis=1))
            if want is None:
                stop = all(bot.state.d_f[0] != -1 for bot in honest)
            else:
                stop = now >= wc.t_change_s - 1e-9 and all(bot.state.d_f[0] == want
                                                             for bot in honest)
            if k >= n_steps or stop:
                break
            sim.step(cmds)
            k += 1
        out = dict(robots=robots, t_stop=k * dt, steps=k)
        if trace:
            out['trace'] = np.stack(rows)
        return out
