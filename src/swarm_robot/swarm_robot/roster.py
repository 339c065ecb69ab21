"""The robot roster: which robots a trial has, their namespaces, markers and radio addresses.

One YAML file (``config/roster.yaml`` of this package) and one function, ``load_roster``, so the
sim, the bridge, the tracker and the scripts all agree on who robot ``i`` is.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import yaml

from swarm_robot.core.params import check, N_ROBOTS

DEFAULT_ROSTER = Path(__file__).resolve().parent.parent / 'config' / 'roster.yaml'


@dataclass(frozen=True)
class RobotEntry:
    """One robot of the roster."""

    id: int
    namespace: str
    marker_id: int | None = None
    radio_address: int | None = None

    def topic(self, name: str) -> str:
        """The fully qualified name of this robot's topic ``name``, e.g. /robot_1/state."""
        return f'/{self.namespace}/{name}'


def default_roster_path() -> Path:
    """The installed roster (share/swarm_robot/config/roster.yaml), else the source one."""
    try:
        from ament_index_python.packages import get_package_share_directory
        p = Path(get_package_share_directory('swarm_robot')) / 'config' / 'roster.yaml'
        if p.is_file():
            return p
    except (ImportError, LookupError, ValueError):
        pass
    return DEFAULT_ROSTER


def load_roster(path: str | Path | None = None, n_robots: int | None = None) -> list[RobotEntry]:
    """Read the roster; with ``n_robots``, the first n entries, made up as robot_<i> past the file.

    Raises ValueError naming the entry and key that is wrong.
    """
    path = Path(path) if path else default_roster_path()
    with open(path, encoding='utf-8') as fh:
        data = yaml.safe_load(fh) or {}
    items = data.get('robots') if isinstance(data, dict) else None
    if not isinstance(items, list):
        raise ValueError(f'{path}: expected a mapping with a list under key "robots"')
    out: list[RobotEntry] = []
    for k, item in enumerate(items):
        if not isinstance(item, dict) or 'id' not in item:
            raise ValueError(f'{path}: robots[{k}] must be a mapping with an "id"')
        unknown = set(item) - {'id', 'namespace', 'marker_id', 'radio_address'}
        if unknown:
            raise ValueError(f'{path}: robots[{k}] has unknown key(s) {sorted(unknown)}; '
                             'allowed: id, namespace, marker_id, radio_address')
        rid = item['id']
        if not isinstance(rid, int) or not 1 <= rid <= 65535:
            raise ValueError(f'{path}: robots[{k}].id={rid!r} is out of range: must be an '
                             'integer in [1, 65535]')
        ns = item.get('namespace', f'robot_{rid}')
        if not isinstance(ns, str) or not ns or not ns.replace('_', 'a').isalnum():
            raise ValueError(f'{path}: robots[{k}].namespace={ns!r} is not allowed: letters, '
                             'digits and _ only')
        out.append(RobotEntry(rid, ns, item.get('marker_id'), item.get('radio_address')))
    ids = [r.id for r in out]
    if len(set(ids)) != len(ids):
        raise ValueError(f'{path}: robot ids must be distinct, got {ids}')
    if n_robots is not None:
        n_robots = check('n_robots', n_robots, N_ROBOTS)
        used = set(ids)
        nxt = 1
        while len(out) < n_robots:
            while nxt in used:
                nxt += 1
            out.append(RobotEntry(nxt, f'robot_{nxt}'))
            used.add(nxt)
        out = out[:n_robots]
    return out
