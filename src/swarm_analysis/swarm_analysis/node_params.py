"""The own settings of swarm_analysis's nodes, each declared once as a spec (ROS-free).

``trial_monitor`` declares ``MONITOR_SPECS`` (``swarm_robot.node_utils.declare``: ROS
descriptors and checks from the specs); scripts/run_trial.sh's options that set the same
quantities (``swarm_analysis.launch_params``) and the docs' tables (docs/parameters.md) use the
same specs.
"""

from __future__ import annotations

from swarm_robot.core.params import param_specs, ParamSpec, PRESETS, ROBOT_ID, SEED

T_END = ParamSpec('float', 0.0, 1e6, lo_open=True, default=1200.0,
                  description='trial time limit T_end, s of sim time')


def _wall_s(default: float, what: str) -> ParamSpec:
    return ParamSpec('float', 0.1, 3600.0, default=default, description=what)


MONITOR_SPECS: dict[str, ParamSpec] = {
    'robot_ids': ParamSpec('ints', ROBOT_ID.lo, ROBOT_ID.hi, default=(1, 2, 3, 4, 5),
                           description='robot ids of the trial (distinct)'),
    't_end': T_END,
    'lost_timeout_s': _wall_s(5.0, 'wall s without a state before a robot is lost'),
    'startup_timeout_s': _wall_s(120.0, 'wall s to wait for /clock to start before giving up'),
    'stall_timeout_s': _wall_s(40.0, 'wall s without /clock progress, once it ran, before '
                               'giving up (longer than the DDS lease, ~20 s, after which a '
                               'lock-step sim drops a killed robot)'),
    'output': ParamSpec('str', default='', description="path of result.json to write ('' = "
                        'do not write)'),
    'trial_id': ParamSpec('str', default='', description='trial id copied into the result'),
    'seed': SEED._replace(default=0, description='seed copied into the result'),
    'parameters_file': ParamSpec('str', default='', description="the trial's parameter file: "
                                 'its text goes into the result, and the strategy and eta it '
                                 'reports are those the robots resolve from it'),
    'preset': ParamSpec('choice', choices=PRESETS, default='paper', description="the robots' "
                        'preset (its accuracy_at unless accuracy_at is given)'),
    'accuracy_at': ParamSpec('choice', choices=('',) + param_specs()['accuracy_at'].choices,
                             default='', description="accuracy at the swarm's decision time "
                             "('end') or at each robot's ('decision'); '' = the preset's"),
}
