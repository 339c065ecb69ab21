"""The core never imports rclpy or swarm_msgs (DESIGN.md: a ROS-free core under thin nodes)."""

import os
from pathlib import Path
import subprocess
import sys

CORE = Path(__file__).resolve().parents[1] / 'swarm_tracker' / 'core'


def test_core_modules_import_without_ros():
    mods = sorted(p.stem for p in CORE.glob('*.py') if p.stem != '__init__')
    code = ('import sys\n'
            + ''.join(f'import swarm_tracker.core.{m}\n' for m in mods)
            + "bad = [m for m in sys.modules if m.split('.')[0] in ('rclpy', 'swarm_msgs')]\n"
            + 'print(bad)\n')
    env = dict(os.environ, PYTHONPATH=str(CORE.parents[1]))
    out = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True, text=True,
                         check=True, timeout=60)
    assert out.stdout.strip() == '[]' and len(mods) >= 8
