"""Test-run isolation for every tier: one random ROS_DOMAIN_ID per run, localhost discovery.

Set here, at import, before any test imports rclpy, so in-process nodes and every process a
system test starts (they inherit the environment) share the run's private domain.
"""

import os

if 'SWARM_TEST_DOMAIN_ID' in os.environ:
    _domain = int(os.environ['SWARM_TEST_DOMAIN_ID'])
else:
    # 102..232: the upper half of Fast DDS's usable range, away from interactive use (0) and
    # from ad-hoc runs that pick 1..101
    _domain = 102 + int.from_bytes(os.urandom(2), 'little') % 131
os.environ['ROS_DOMAIN_ID'] = str(_domain)
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.pop('ROS_LOCALHOST_ONLY', None)


def pytest_report_header(config):
    return f'ROS_DOMAIN_ID={_domain} ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST'
