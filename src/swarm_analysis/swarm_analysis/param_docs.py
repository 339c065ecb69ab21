"""The docs' parameter tables, generated from the specs (the one declaration of each quantity).

``python -m swarm_analysis.param_docs`` rewrites every generated block of the docs;
``--check`` only compares (exit 1 and the names of the stale blocks if one differs; a test runs
it). A block is the text between ``<!-- params:NAME -->`` and ``<!-- /params -->`` in a
markdown file of docs/ or README.md; NAME is a key of ``tables()``.
"""

from __future__ import annotations

import argparse
from pathlib import Path
import re
import sys

from swarm_robot.core.params import dataclass_specs, robot_table, spec_table

BLOCK = re.compile(r'(<!-- params:(?P<name>[a-z_]+) -->\n)(?P<body>.*?)(<!-- /params -->)',
                   re.S)


def tables() -> dict[str, str]:
    """Every generated table by block name."""
    from swarm_analysis.launch_params import flag_table
    from swarm_analysis.node_params import MONITOR_SPECS
    from swarm_robot.node_params import ROBOT_NODE_SPECS
    from swarm_sim.core.arena import ArenaParams
    from swarm_sim.core.kinematics import BodyParams
    from swarm_sim.core.protocol import BridgeParams
    from swarm_sim.core.radio import RadioParams
    from swarm_sim.core.tof import ToFParams
    from swarm_sim.core.world import WorldConfig
    from swarm_sim.node_params import camera_specs, PLUGGED, SIM_NODE_SPECS, VIRTUAL_SWARM_SPECS
    from swarm_sim.radio_bridge import ClockParams

    return {
        'robot': robot_table(),
        'robot_node': spec_table(ROBOT_NODE_SPECS),
        'world': spec_table(dataclass_specs(WorldConfig)),
        'arena': spec_table(dataclass_specs(ArenaParams)),
        'body': spec_table(dataclass_specs(BodyParams)),
        'tof': spec_table(dataclass_specs(ToFParams)),
        'radio': spec_table(dataclass_specs(RadioParams)),
        'sim_node': spec_table(SIM_NODE_SPECS),
        'sim_node_camera': spec_table(camera_specs()),
        'virtual_swarm': spec_table({**VIRTUAL_SWARM_SPECS, 'plugged': PLUGGED}),
        'radio_bridge': spec_table({**dataclass_specs(BridgeParams),
                                    **dataclass_specs(ClockParams)}),
        'trial_monitor': spec_table(MONITOR_SPECS),
        'run_trial': flag_table(),
    }


def doc_files(root: Path) -> list[Path]:
    """The markdown files that may hold generated blocks."""
    return sorted((root / 'docs').glob('*.md')) + [root / 'README.md']


def render(text: str, made: dict[str, str]) -> str:
    """``text`` with every generated block replaced by its table (unknown names: ValueError)."""
    def one(m):
        name = m.group('name')
        if name not in made:
            raise ValueError(f'unknown parameter table {name!r}: known are {", ".join(made)}')
        return m.group(1) + made[name] + m.group(4)
    return BLOCK.sub(one, text)


def main(argv=None) -> int:
    """Rewrite (or with --check compare) the generated blocks of the docs."""
    p = argparse.ArgumentParser(prog='python -m swarm_analysis.param_docs',
                                description="Generate the docs' parameter tables from the "
                                            'specs.')
    p.add_argument('--root', default=str(Path(__file__).resolve().parents[3]),
                   help='repository root (default: the one this file is in)')
    p.add_argument('--check', action='store_true', help='only compare; exit 1 when stale')
    args = p.parse_args(argv)
    made = tables()
    stale = []
    for path in doc_files(Path(args.root)):
        if not path.is_file():
            continue
        text = path.read_text(encoding='utf-8')
        new = render(text, made)
        if new != text:
            stale.append(path.name)
            if not args.check:
                path.write_text(new, encoding='utf-8')
    if args.check and stale:
        print('stale parameter tables in ' + ', '.join(stale) + ': run python -m '
              'swarm_analysis.param_docs', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
