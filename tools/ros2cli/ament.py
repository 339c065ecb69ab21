"""Ament resource-index look-ups, as ros2cli does them (no ROS import needed)."""

from __future__ import annotations

import os
from pathlib import Path


def prefixes() -> list[Path]:
    """The prefixes of AMENT_PREFIX_PATH, in order, first one wins."""
    return [Path(p) for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]


def packages() -> dict[str, Path]:
    """Every package registered in the ament index, mapped to its prefix."""
    found: dict[str, Path] = {}
    for prefix in prefixes():
        index = prefix / 'share' / 'ament_index' / 'resource_index' / 'packages'
        if index.is_dir():
            for marker in index.iterdir():
                found.setdefault(marker.name, prefix)
    return found


def package_prefix(name: str) -> Path | None:
    """The prefix that holds package ``name``, or None."""
    return packages().get(name)


def executables(name: str) -> list[str]:
    """The executables of package ``name``: the executable files in ``<prefix>/lib/<name>``."""
    prefix = package_prefix(name)
    if prefix is None:
        return []
    lib = prefix / 'lib' / name
    if not lib.is_dir():
        return []
    return sorted(p.name for p in lib.iterdir()
                  if p.is_file() and os.access(p, os.X_OK) and not p.name.startswith('.'))
