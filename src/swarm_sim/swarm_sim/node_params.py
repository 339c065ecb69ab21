"""The settings of swarm_sim's nodes, each declared once as a spec (ROS-free).

``sim_node`` declares ``SIM_NODE_SPECS`` with ``swarm_robot.node_utils.declare``: the world's
quantities (``n_robots``, ``fill``, ``dt``, ``world_file``) share the specs of
``swarm_sim.core.world.WorldConfig``, the seed the one of ``swarm_robot.core.params``; the rest
are the node's own. docs/parameters.md is generated from these specs.
"""

from __future__ import annotations

from swarm_robot.core.params import param_specs, ParamSpec, SEED, SensingParams
from swarm_sim.core.live import ACCEL_MODELS
from swarm_sim.core.world import WorldConfig

_W = WorldConfig.SPECS
_WD = WorldConfig()
_R = param_specs()
_SD = SensingParams()


def _period(default: float, what: str) -> ParamSpec:
    return ParamSpec('float', 0.001, 10.0, default=default, description=what)


SIM_NODE_SPECS: dict[str, ParamSpec] = {
    'n_robots': _W['n_robots']._replace(default=_WD.n_robots),
    'seed': SEED._replace(default=0),
    'fill': _W['fill']._replace(default=_WD.fill),
    'world_file': _W['pattern_file']._replace(default='', description='world.txt pattern '
                                              "file instead of a random pattern ('' = draw "
                                              'one from seed and fill)'),
    'sensor': _W['sensor']._replace(default=_WD.sensor, description='sensor model of the '
                                    'sample windows (swarm_sim.core.sensors): ideal, the '
                                    "authors' drawn energies (gamma) or the accelerometer "
                                    'model fitted to the real robots'),
    'dt': _W['dt']._replace(default=_WD.dt),
    # the robots' own parameters of these names (the trial's one parameter file gives both):
    # the windows the sim makes are the ones the robots' batch twins sense
    'window_s': _R['window_s']._replace(default=_SD.window_s, description="the robots' "
                                        'sample window, s (the windows the sim makes)'),
    'rate_hz': _R['rate_hz']._replace(default=_SD.rate_hz, description="the robots' IMU "
                                      'sample rate, Hz (the windows the sim makes)'),
    'fill_after': ParamSpec('float', -1.0, 1.0, default=-1.0, description='beyond the paper: '
                            'the surface changes to this fill ratio at t_change_s (-1 = a '
                            'fixed surface; docs/studies.md)'),
    't_change_s': _W['t_change_s']._replace(default=_WD.t_change_s),
    'rtf': ParamSpec('float', 0.01, 10000.0, default=20.0, description='target real-time '
                     'factor when free-running (sim s per wall s)'),
    'lockstep': ParamSpec('bool', default=False, description='step only when every robot has '
                          'answered the previous step with a wheel command'),
    'tof_period_s': _period(0.05, 'ToF period, s of sim time (every step in lock-step)'),
    'pose_period_s': _period(0.1, 'ground-truth pose period, s of sim time'),
    'wait_for_robots_s': ParamSpec('float', 0.0, 3600.0, default=20.0, description='wall s '
                                   'to wait, before the first step, for every robot and '
                                   'listener to match'),
    'extra_subscribers': ParamSpec('int', 0, 100, default=0, description='listeners besides '
                                   'the robots and the monitor to wait for (1: a recorder)'),
    'lockstep_timeout_s': ParamSpec('float', 0.01, 3600.0, default=2.0, description='lock-step: '
                                    'wall s after which the late robots are named'),
    'lockstep_skip_late': ParamSpec('bool', default=False, description='lock-step: after the '
                                    'timeout, step on without the late robots (default: wait '
                                    'for every robot however long it takes)'),
    't_stop': ParamSpec('float', 0.0, 1e9, default=0.0, description='stop stepping at this '
                        'sim time, s (0 = never)'),
    'camera': ParamSpec('bool', default=False, description='render and publish the overhead '
                        'camera (the camera_* parameters are declared only then)'),
}


def camera_specs() -> dict[str, ParamSpec]:
    """sim_node's camera settings (declared with camera:=true), defaults from swarm_tracker's
    RenderSettings (imported here, so a sim without a camera does not load swarm_tracker)."""
    from swarm_tracker.core.render import RenderSettings

    d = RenderSettings()
    px = dict(lo=16, hi=20000)
    return {
        'camera_period_s': ParamSpec('float', 1e-6, 3600.0, default=0.5, description='camera '
                                     'frame period, s of sim time'),
        'camera_config_file': ParamSpec('str', default='', description='tracker/arena YAML of '
                                        "the markers drawn ('' = swarm_tracker's)"),
        'camera_width_px': ParamSpec('int', default=d.width, description='frame width, px',
                                     **px),
        'camera_height_px': ParamSpec('int', default=d.height, description='frame height, px',
                                      **px),
        'camera_focal_px': ParamSpec('float', 1.0, 1e6, default=d.focal_px,
                                     description='focal length, px'),
        'camera_blur_sigma_px': ParamSpec('float', 0.0, 50.0, default=d.blur_sigma_px,
                                          description='Gaussian blur sigma, px'),
        'camera_noise_sigma': ParamSpec('float', 0.0, 100.0, default=d.noise_sigma,
                                        description='sensor noise sigma, grey levels'),
        'camera_frame_id': ParamSpec('str', default='camera', description='frame_id of the '
                                     'images'),
    }


TIME_SCALE = ParamSpec('float', 0.1, 10.0, default=1.0, description='real-time factor of '
                       'the virtual robots (trial s per wall s; give radio_bridge the same '
                       'time_scale)')

VIRTUAL_SWARM_SPECS: dict[str, ParamSpec] = {
    **{k: SIM_NODE_SPECS[k] for k in ('n_robots', 'seed', 'fill', 'world_file', 'dt')},
    'sensor': ParamSpec('choice', choices=ACCEL_MODELS, default='ideal', description='the '
                        'accelerometer stream the virtual robots sense (swarm_sim.core.live): a '
                        'clean vibration on vibrating tiles, or the accelerometer model'),
    'pty_link': ParamSpec('str', default='', description='path of the symlink to the pty '
                          '(required)'),
    'rtf': TIME_SCALE,
    'accel_chunk_s': ParamSpec('float', 0.001, 1.0, default=0.05, description='period at '
                               'which the World synthesises accelerometer samples, s (it runs '
                               'at most this far ahead of the radio)'),
    'tof_period_s': SIM_NODE_SPECS['tof_period_s'],
    'pose_period_s': SIM_NODE_SPECS['pose_period_s'],
    'radio_loss': ParamSpec('float', 0.0, 1.0, default=0.0, description='per-attempt loss '
                            'probability of the radio channel'),
    'clock_ppm': ParamSpec('float', 0.0, 1000.0, default=30.0, description="bound of the "
                           "robots' crystal errors (uniform in +-ppm), ppm"),
}
PLUGGED = ParamSpec('bool', default=True, description='whether the gateway is plugged in '
                    '(changeable at run time)')
