"""The own settings of robot_node, each declared once as a spec (ROS-free).

``robot_node`` declares these and every core parameter (``swarm_robot.core.params``) with
``swarm_robot.node_utils.declare``; docs/parameters.md is generated from the same specs.
"""

from __future__ import annotations

from swarm_robot.core.params import (
    DROP_PROB,
    FAULTS,
    N_ROBOTS,
    ParamSpec,
    PRESETS,
    ROBOT_ID,
    SEED,
)
from swarm_robot.core.robot import SAMPLE_SOURCES

ROBOT_NODE_SPECS: dict[str, ParamSpec] = {
    'robot_id': ROBOT_ID._replace(lo=0, default=0, description="this robot's id, 1..65535 "
                                  '(required: 0 = not given)'),
    'preset': ParamSpec('choice', choices=PRESETS, default='paper', description='parameter '
                        'preset: the defaults of every core parameter'),
    'seed': SEED._replace(default=0),
    'n_robots': N_ROBOTS._replace(default=5, description='robots in the trial (robot_id is '
                                  'in 1..n_robots)'),
    'drop_prob': DROP_PROB._replace(default=0.0),
    'lockstep': ParamSpec('bool', default=False, description="step on the sim's StepSync "
                          '(lock-step) instead of the clock'),
    'sample_source': ParamSpec('choice', choices=SAMPLE_SOURCES, default='request',
                               description='sample windows: requested from the sim (request) '
                               'or cut from a streamed IMU (stream, the radio bridge)'),
    'control_period_s': ParamSpec('float', 0.001, 10.0, default=0.05, description='control '
                                  'period, s of sim time (a lock-step sim: its dt)'),
    'state_period_s': ParamSpec('float', 0.01, 3600.0, default=1.0, description='RobotState '
                                'heartbeat period, s of sim time'),
    'fault': ParamSpec('choice', choices=('honest',) + FAULTS, default='honest',
                       description='beyond the paper: make this robot faulty: sensor stuck at '
                       '0 / 1, silent radio, liar (broadcasts 1 - O), fixed opinion 0 / 1'),
}
