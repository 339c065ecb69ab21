"""Sample records in the formats the field reads: the real swarm's CSV, the authors' log folder.

``write_real_csv(records, path)``: one run as the real swarm's CSV (the columns of
``data/real-calibration/CAL_*.csv``), one row per sample: Timestamp (s), ROV Number (robot,
from 1), Marker ID (= robot), X Meter, Y Meter, Energy, Alpha, Beta, Belief, d_f (2: the
records do not carry the decision), Swarm Send (the robot's samples so far: u- broadcasts once
per sample), Swarm Recv, Collision Time, Sense Time (0: not in the records). Every cell is
filled, since the authors' reader drops rows with an empty cell; a sample without an energy
(the ideal sensor) is written with ``None`` there and is therefore not a sample to a reader of
this format. ``read_real_csv`` (``realdata``) reads it back.

``write_webots_folder(records, world, folder, index)``: one run as the per-trial folder of the
authors' simulator, what ``python/webots_log_processor.py`` of ThiemenSiemensmaRUG/RugBotSim
reads: ``world.txt`` (vibrating tiles, ``col,row`` a line, as ours) and
``webots_log_<index>.txt``, one line per sample with 19 comma-separated numbers: print flag
(1), time s, robot id, measurement (E), message (the observation sent), belief p, alpha, beta,
sends, receives, alpha / (alpha + beta), the mean of the robot's own observations so far, x,
y in the simulator's frame (y' = arena size - y; the processor maps it back with |1 - y'|),
random-walk time, collision-avoidance time, sample time, decision time (0 where unknown) and
d_f (2). ``read_webots_folder`` reads it back (our own parser of that line format).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from swarm_analysis.core.realdata import SampleRecords

REAL_COLUMNS = ('Timestamp', 'ROV Number', 'Marker ID', 'X Meter', 'Y Meter', 'Energy', 'Alpha',
                'Beta', 'Belief', 'd_f', 'Swarm Send', 'Swarm Recv', 'Collision Time',
                'Sense Time')
WEBOTS_COLUMNS = ('print_bool', 'time', 'robot_id', 'measurement', 'message', 'beta_belief',
                  'beta_alpha', 'beta_beta', 'sends', 'recvs', 'beta_mean', 'beta_onboard_mean',
                  'pos_x', 'pos_y', 'rw_time', 'ca_time', 'sample_time', 'decision_time', 'd_f')
NO_DECISION = 2


def _one_run(records: SampleRecords) -> SampleRecords:
    if len(records) and np.unique(records.run).size != 1:
        raise ValueError(f'records hold {np.unique(records.run).size} runs: export one run a '
                         'file (records.runs())')
    order = np.lexsort((records.robot, records.t))
    return records.select(order)


def _per_robot_count(robot: np.ndarray) -> np.ndarray:
    """1, 2, ... per robot, in row order."""
    out = np.zeros(robot.size, dtype=np.int64)
    seen: dict[int, int] = {}
    for i, r in enumerate(robot.tolist()):
        seen[r] = seen.get(r, 0) + 1
        out[i] = seen[r]
    return out


def _own_mean(robot: np.ndarray, obs: np.ndarray) -> np.ndarray:
    """Running mean of each robot's own observations (NaN where an observation is unknown)."""
    out = np.full(robot.size, np.nan)
    tot: dict[int, list] = {}
    for i, (r, o) in enumerate(zip(robot.tolist(), obs.tolist())):
        s = tot.setdefault(r, [0, 0])
        if o >= 0:
            s[0] += o
            s[1] += 1
        out[i] = s[0] / s[1] if s[1] else np.nan
    return out


def write_real_csv(records: SampleRecords, path: str | Path) -> Path:
    """One run as the real swarm's CSV (see module doc)."""
    rec = _one_run(records)
    path = Path(path)

    def cell(v):
        return np.where(np.isfinite(v), v, None).astype(object)
    df = pd.DataFrame({
        'Timestamp': rec.t, 'ROV Number': rec.robot, 'Marker ID': rec.robot.astype(float),
        'X Meter': rec.x, 'Y Meter': rec.y, 'Energy': cell(rec.energy),
        'Alpha': cell(rec.alpha), 'Beta': cell(rec.beta), 'Belief': cell(rec.belief),
        'd_f': NO_DECISION, 'Swarm Send': _per_robot_count(rec.robot), 'Swarm Recv': 0,
        'Collision Time': 0, 'Sense Time': 0})
    df.to_csv(path, na_rep='None', float_format='%.17g')
    return path


def write_webots_folder(records: SampleRecords, world: np.ndarray, folder: str | Path,
                        index: int = 0) -> Path:
    """One run as the authors' per-trial folder (see module doc); returns the log file."""
    rec = _one_run(records)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    w = np.asarray(world, dtype=bool)
    rows, cols = np.nonzero(w)
    (folder / 'world.txt').write_text(''.join(f'{c},{r}\n' for r, c in zip(rows, cols)))
    n = len(rec)
    ab = rec.alpha + rec.beta
    cols_out = np.column_stack([
        np.ones(n), rec.t, rec.robot, rec.energy, rec.obs, rec.belief, rec.alpha, rec.beta,
        _per_robot_count(rec.robot), np.zeros(n), np.where(ab > 0, rec.alpha / ab, np.nan),
        _own_mean(rec.robot, rec.obs), rec.x, rec.size_m - rec.y, np.zeros(n), np.zeros(n),
        np.zeros(n), np.zeros(n), np.full(n, NO_DECISION)])
    log = folder / f'webots_log_{int(index)}.txt'
    with log.open('w') as fh:
        for row in cols_out:
            fh.write(','.join(repr(float(v)) for v in row) + '\n')
    return log


def read_webots_folder(folder: str | Path, run_name: str | None = None, size_m: float = 1.0,
                       tiles_per_side: int = 5) -> SampleRecords:
    """The samples of an authors'-format trial folder (its ``webots_log_*.txt``): lines with
    at least 10 commas are data (the processor's rule), other lines are skipped."""
    folder = Path(folder)
    logs = sorted(folder.glob('webots_log_*.txt'))
    if len(logs) != 1:
        raise ValueError(f'{folder}: expected one webots_log_<i>.txt, found {len(logs)}')
    data = []
    for k, line in enumerate(logs[0].read_text().splitlines(), 1):
        if line.count(',') < 10:
            continue
        vals = line.split(',')
        if len(vals) != len(WEBOTS_COLUMNS):
            raise ValueError(f'{logs[0]}:{k}: {len(vals)} fields, expected '
                             f'{len(WEBOTS_COLUMNS)}')
        try:
            data.append([float(v) for v in vals])
        except ValueError:
            raise ValueError(f'{logs[0]}:{k}: a field is not a number') from None
    a = np.array(data, dtype=float).reshape(-1, len(WEBOTS_COLUMNS))
    c = {name: a[:, j] for j, name in enumerate(WEBOTS_COLUMNS)}
    obs = np.where(np.isfinite(c['message']), c['message'], -1).astype(np.int8)
    return SampleRecords.from_columns(
        robot=c['robot_id'].astype(np.int32), t=c['time'], x=c['pos_x'],
        y=size_m - c['pos_y'], energy=c['measurement'], obs=obs, alpha=c['beta_alpha'],
        beta=c['beta_beta'], belief=c['beta_belief'],
        run_names=(run_name or folder.name,), size_m=size_m, tiles_per_side=tiles_per_side)
