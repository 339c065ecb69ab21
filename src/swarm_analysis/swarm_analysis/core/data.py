"""Where the repository's data sets are: found relative to the repository, never a machine path.

The real calibration runs of the physical swarm (CAL_1.csv, CAL_2.csv, world.txt; provenance and
licence in data/real-calibration/README.md) live in the repository's `data/real-calibration/`.
The workspace is built with `colcon build --symlink-install`, so this module's resolved path is
inside the source tree and the repository root is four folders up. `SWARM_REAL_CALIBRATION_DIR`
names another folder holding the same files (e.g. for an installed, non-symlinked package).
"""

import os
from pathlib import Path

REAL_CALIBRATION_FILES = ('CAL_1.csv', 'CAL_2.csv', 'world.txt')
ENV_VAR = 'SWARM_REAL_CALIBRATION_DIR'


def repo_root() -> Path:
    """The repository holding this source file (src/swarm_analysis/swarm_analysis/core/data.py)."""
    return Path(__file__).resolve().parents[4]


def real_calibration_dir() -> Path:
    """The folder of the real calibration runs; FileNotFoundError naming what is missing."""
    env = os.environ.get(ENV_VAR)
    folder = Path(env) if env else repo_root() / 'data' / 'real-calibration'
    missing = [n for n in REAL_CALIBRATION_FILES if not (folder / n).is_file()]
    if missing:
        origin = f'${ENV_VAR}' if env else 'the repository'
        raise FileNotFoundError(
            f'real calibration data: {", ".join(missing)} not in {folder} (from {origin}); '
            'the files are part of the repository (data/real-calibration/README.md)')
    return folder
