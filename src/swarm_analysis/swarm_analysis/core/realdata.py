"""One record type for vibration samples, and readers that fill it.

``SampleRecords`` holds one row per vibration sample (one robot's 500 ms window), as numpy
columns, so every analysis (threshold calibration, sim-vs-real similarity) runs unchanged on
the real swarm's recordings, on simulated runs and on recorded live trials:

=========  =======  ====================================================================
column     dtype    meaning
=========  =======  ====================================================================
run        int32    index into ``run_names`` (one run = one trial / one recording)
robot      int32    robot id as the source numbers it (real data: 1-5; simulation: 0-based)
t          float64  time of the sample in s since the run's start
x, y       float64  position in arena coordinates, m (origin at a corner)
col, row   int16    tile of (x, y): col = floor(x / tile), row = n - 1 - floor(y / tile)
energy     float64  RMS of the high-passed accelerometer magnitude, m/s^2 (NaN: none)
obs        int8     the observation the robot used (0/1), -1 if the source does not say
alpha,     float64  the robot's Beta posterior and belief p after the sample (NaN: unknown)
beta,
belief
=========  =======  ====================================================================

Readers:

- ``read_real_csv``: the authors' tracker + radio CSV (data/real-calibration/CAL_*.csv). Rows
  whose ``Energy`` is the string ``None`` are tracking-only frames and are skipped; other
  ``None`` cells become NaN. The CSV does not carry the robot's observation (``obs = -1``):
  its threshold is what the calibration estimates.
- ``read_records`` / ``write_records``: our own tidy file (CSV or Parquet) with the columns
  above plus a ``run_name`` column; that is what simulated and live runs are saved as.
- ``read_bag_records``: a rosbag2 folder of a live trial (scripts/run_trial.sh): one sample
  per increase of a robot's ``RobotState.own_observations``, with its ``last_energy``, the
  observation (whether ``own_positive`` rose), alpha / beta / belief, and the robot's pose at
  that time from ``/robot_<i>/pose_gt`` (the sim's ground truth) or, failing that,
  ``/robot_<i>/pose_tracked`` (the overhead tracker); time is the bag's (sim) time.
- ``load_records``: any of these, by looking at the path (a folder with metadata.yaml is a
  bag) and the header.
- ``read_world``: world.txt (vibrating tiles as ``col,row`` lines) -> bool grid [row, col].
"""

from __future__ import annotations

import csv
import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np
import pandas as pd

from swarm_sim.core.arena import ArenaParams, load_world, tile_index

COLUMNS = ('run', 'robot', 't', 'x', 'y', 'col', 'row', 'energy', 'obs', 'alpha', 'beta',
           'belief')
_DTYPES = {'run': np.int32, 'robot': np.int32, 't': np.float64, 'x': np.float64,
           'y': np.float64, 'col': np.int16, 'row': np.int16, 'energy': np.float64,
           'obs': np.int8, 'alpha': np.float64, 'beta': np.float64, 'belief': np.float64}
# the authors' CSV header -> our column
REAL_CSV_COLUMNS = {'Timestamp': 't', 'ROV Number': 'robot', 'X Meter': 'x', 'Y Meter': 'y',
                    'Energy': 'energy', 'Alpha': 'alpha', 'Beta': 'beta', 'Belief': 'belief'}


def tile_of(x, y, size_m: float = 1.0, tiles_per_side: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """Tile (col, row) of points, world.txt convention: row = n - 1 - floor(y / tile)."""
    col, row = tile_index(x, y, ArenaParams(size_m=size_m, tiles_per_side=tiles_per_side))
    return col.astype(np.int16), row.astype(np.int16)


@dataclass(frozen=True)
class SampleRecords:
    """Vibration samples as numpy columns (see the module docstring for the columns)."""

    run: np.ndarray
    robot: np.ndarray
    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    col: np.ndarray
    row: np.ndarray
    energy: np.ndarray
    obs: np.ndarray
    alpha: np.ndarray
    beta: np.ndarray
    belief: np.ndarray
    run_names: tuple[str, ...] = field(default=())
    size_m: float = 1.0
    tiles_per_side: int = 5

    def __post_init__(self):
        n = None
        for name in COLUMNS:
            arr = np.asarray(getattr(self, name)).reshape(-1).astype(_DTYPES[name], copy=False)
            object.__setattr__(self, name, arr)
            if n is None:
                n = arr.size
            elif arr.size != n:
                raise ValueError(f'column {name} has {arr.size} entries, column run has {n}')
        names = tuple(str(s) for s in self.run_names)
        if n and not names:
            names = tuple(f'run{i}' for i in range(int(self.run.max()) + 1))
        object.__setattr__(self, 'run_names', names)
        if n and (self.run.min() < 0 or self.run.max() >= len(names)):
            raise ValueError(f'run indices must be in [0, {len(names) - 1}] (one per run name)')
        if not (self.size_m > 0):
            raise ValueError(f'size_m={self.size_m} is out of range: must be > 0')
        if self.tiles_per_side < 1:
            raise ValueError(f'tiles_per_side={self.tiles_per_side} is out of range: '
                             'must be >= 1')

    def __len__(self) -> int:
        return int(self.run.size)

    @classmethod
    def from_columns(cls, *, run=None, robot, t, x, y, energy=None, obs=None, alpha=None,
                     beta=None, belief=None, col=None, row=None, run_names: Sequence[str] = (),
                     size_m: float = 1.0, tiles_per_side: int = 5) -> 'SampleRecords':
        """Build from whatever columns a source has; missing ones become NaN / -1 / 0.

        ``col``/``row`` default to the tile of (x, y). For a batch-engine run, pass
        ``run=trial``.
        """
        x = np.asarray(x, dtype=float).reshape(-1)
        n = x.size

        def _or(v, fill, dtype):
            return np.full(n, fill, dtype=dtype) if v is None else np.asarray(v).reshape(-1)
        if col is None or row is None:
            col, row = tile_of(x, y, size_m, tiles_per_side)
        return cls(run=_or(run, 0, np.int32), robot=robot, t=t, x=x, y=y, col=col, row=row,
                   energy=_or(energy, np.nan, float), obs=_or(obs, -1, np.int8),
                   alpha=_or(alpha, np.nan, float), beta=_or(beta, np.nan, float),
                   belief=_or(belief, np.nan, float), run_names=tuple(run_names),
                   size_m=size_m, tiles_per_side=tiles_per_side)

    def select(self, mask) -> 'SampleRecords':
        """The records where ``mask`` (bool or index array) holds; run names are kept."""
        return dataclasses.replace(self, **{c: getattr(self, c)[mask] for c in COLUMNS})

    def runs(self) -> Iterable[tuple[str, 'SampleRecords']]:
        """(run name, records of that run) for each run present."""
        for i in np.unique(self.run):
            yield self.run_names[i], self.select(self.run == i)

    def to_frame(self) -> pd.DataFrame:
        """A pandas DataFrame with the columns and a ``run_name`` column."""
        df = pd.DataFrame({c: getattr(self, c) for c in COLUMNS})
        df.insert(1, 'run_name', np.asarray(self.run_names, dtype=object)[self.run]
                  if len(self) else np.array([], dtype=object))
        return df

    @classmethod
    def from_frame(cls, df: pd.DataFrame, size_m: float = 1.0,
                   tiles_per_side: int = 5) -> 'SampleRecords':
        """Inverse of ``to_frame`` (run indices are rebuilt from ``run_name`` if present)."""
        missing = [c for c in COLUMNS if c not in df.columns and c != 'run']
        if missing:
            raise ValueError(f'sample records lack column(s) {missing}')
        if 'run_name' in df.columns:
            labels = df['run_name'].astype(str).to_numpy()
            order = pd.unique(labels)  # runs keep their first-appearance order
            run = pd.Categorical(labels, categories=order).codes
            names = tuple(order)
        else:
            run = df['run'].to_numpy()
            names = ()
        cols = {c: df[c].to_numpy() for c in COLUMNS if c != 'run'}
        return cls(run=run, run_names=names, size_m=size_m, tiles_per_side=tiles_per_side,
                   **cols)


def concat(records: Sequence[SampleRecords]) -> SampleRecords:
    """Concatenate record sets; runs of different sets stay different runs."""
    if not records:
        raise ValueError('concat needs at least one SampleRecords')
    names: list[str] = []
    parts = {c: [] for c in COLUMNS}
    for rec in records:
        if (rec.size_m, rec.tiles_per_side) != (records[0].size_m, records[0].tiles_per_side):
            raise ValueError('cannot concatenate records of different arenas')
        offset = len(names)
        names.extend(rec.run_names)
        for c in COLUMNS:
            parts[c].append(getattr(rec, c) + offset if c == 'run' else getattr(rec, c))
    # make duplicate names unique so runs stay distinguishable
    seen: dict[str, int] = {}
    unique = []
    for n in names:
        seen[n] = seen.get(n, 0) + 1
        unique.append(n if seen[n] == 1 else f'{n}#{seen[n]}')
    return SampleRecords(run_names=tuple(unique), size_m=records[0].size_m,
                         tiles_per_side=records[0].tiles_per_side,
                         **{c: np.concatenate(parts[c]) for c in COLUMNS})


def check_csv_shape(path: str | Path) -> list[str]:
    """The header of a CSV file whose every row has the header's number of fields.

    ValueError naming the first line that does not (a row cut short, a file truncated in the
    middle of a row, a stray separator), or the last line when it has no line end (a file cut
    inside its last row). Quoted fields are honoured (the csv module's parser).
    """
    path = Path(path)
    with path.open(newline='') as fh:
        reader = csv.reader(fh)
        try:
            header = next(reader)
        except StopIteration:
            raise ValueError(f'{path}: empty file, no header line') from None
        n = len(header)
        for row in reader:
            if len(row) != n and row:
                raise ValueError(f'{path}:{reader.line_num}: {len(row)} field(s), the header '
                                 f'has {n}: the row is cut short or damaged')
    with path.open('rb') as fh:
        size = fh.seek(0, 2)
        last = fh.seek(size - 1) is not None and fh.read(1) if size else b'\n'
        if last not in (b'\n', b'\r'):
            raise ValueError(f'{path}:{reader.line_num}: the last line has no line end: the '
                             'file is cut inside its last row')
    return header


def _numeric(df: pd.DataFrame, path: Path, column: str, *, integer: bool = False,
             lo: float = -np.inf, hi: float = np.inf, missing_ok: bool = False) -> np.ndarray:
    """A column as floats; ValueError naming the line (header = line 1) of the first bad value."""
    raw = df[column]
    values = pd.to_numeric(raw, errors='coerce').to_numpy(dtype=float)
    bad = ~np.isfinite(values) & ~(missing_ok & raw.isna().to_numpy())
    bad |= np.isfinite(values) & ((values < lo) | (values > hi))
    if integer:
        bad |= np.isfinite(values) & (values != np.round(values))
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        what = 'an integer' if integer else 'a number'
        raise ValueError(f'{path}:{df.index[i] + 2}: {column}={raw.iloc[i]!r} is not {what} in '
                         f'[{lo:g}, {hi:g}]')
    return values


def read_real_csv(path: str | Path, run_name: str | None = None, size_m: float = 1.0,
                  tiles_per_side: int = 5) -> SampleRecords:
    """The vibration samples of one run of the authors' CSV (rows with an Energy value).

    The whole file is checked first: every row complete (``check_csv_shape``), and on every row
    a finite Timestamp >= 0, a robot number >= 1, positions inside the arena (a 0.1 m margin
    for the tracker's error), and Energy, Alpha, Beta (>= 0) and Belief (in [0, 1]) either
    numbers or missing (``None``); a bad value is a ValueError naming its line.
    """
    path = Path(path)
    header = check_csv_shape(path)
    missing = [c for c in REAL_CSV_COLUMNS if c not in header]
    if missing:
        raise ValueError(f'{path}: not a real-swarm CSV, column(s) {missing} missing')
    df = pd.read_csv(path, na_values=['None'], keep_default_na=True, dtype=str)
    margin = 0.1
    _numeric(df, path, 'Timestamp', lo=0.0)
    _numeric(df, path, 'ROV Number', integer=True, lo=1, hi=10**6)
    for col in ('X Meter', 'Y Meter'):
        _numeric(df, path, col, lo=-margin, hi=size_m + margin)
    _numeric(df, path, 'Energy', lo=0.0, missing_ok=True)
    for col, lo, hi in (('Alpha', 0.0, np.inf), ('Beta', 0.0, np.inf), ('Belief', 0.0, 1.0)):
        _numeric(df, path, col, lo=lo, hi=hi, missing_ok=True)
    df = pd.read_csv(path, na_values=['None'], keep_default_na=True)
    df = df[df['Energy'].notna()]
    df = df.sort_values(['ROV Number', 'Timestamp'], kind='stable')
    cols = {ours: df[theirs].to_numpy(dtype=float) for theirs, ours in REAL_CSV_COLUMNS.items()}
    return SampleRecords.from_columns(
        run=np.zeros(len(df), dtype=np.int32), run_names=(run_name or path.stem,),
        robot=cols['robot'].astype(np.int32), t=cols['t'], x=cols['x'], y=cols['y'],
        energy=cols['energy'], alpha=cols['alpha'], beta=cols['beta'], belief=cols['belief'],
        size_m=size_m, tiles_per_side=tiles_per_side)


def records_from_batch(batch_records: Sequence[dict], size_m: float = 1.0,
                       tiles_per_side: int = 5) -> SampleRecords:
    """Samples of batch-engine trials (``run_batch(..., log_samples=True).records``).

    Each trial becomes one run named ``seed<s>-trial<j>``; its ``samples`` dict holds the
    lists robot (0-based), time, x, y, obs, and energy, alpha, beta, p (the belief) where the
    batch engine logs them. Robots are numbered from 1 here, as on the real swarm.
    """
    parts = []
    for rec in batch_records:
        if 'samples' not in rec:
            raise ValueError('batch record without samples: run the batch with '
                             'log_samples=True')
        s = rec['samples']

        def col(key):
            return np.asarray(s[key], dtype=float) if key in s else None
        parts.append(SampleRecords.from_columns(
            robot=np.asarray(s['robot'], dtype=np.int32) + 1, t=col('time'), x=col('x'),
            y=col('y'), obs=np.asarray(s['obs'], dtype=np.int8), energy=col('energy'),
            alpha=col('alpha'), beta=col('beta'), belief=col('p'),
            run_names=(f'seed{rec["seed"]}-trial{rec["trial"]}',), size_m=size_m,
            tiles_per_side=tiles_per_side))
    return concat(parts)


def write_records(records: SampleRecords, path: str | Path) -> Path:
    """Write records as CSV (``.csv``) or Parquet (``.parquet``)."""
    path = Path(path)
    df = records.to_frame()
    if path.suffix == '.parquet':
        df.to_parquet(path, index=False)
    elif path.suffix == '.csv':
        df.to_csv(path, index=False)
    else:
        raise ValueError(f'{path}: unknown record file type {path.suffix!r}: use .csv or '
                         '.parquet')
    return path


def read_records(path: str | Path, size_m: float = 1.0, tiles_per_side: int = 5
                 ) -> SampleRecords:
    """Read our own record file (CSV or Parquet) written by ``write_records``."""
    path = Path(path)
    if path.suffix == '.parquet':
        df = pd.read_parquet(path)
    else:
        check_csv_shape(path)
        df = pd.read_csv(path, na_values=['None'])
    return SampleRecords.from_frame(df, size_m, tiles_per_side)


def load_records(path: str | Path, run_name: str | None = None, size_m: float = 1.0,
                 tiles_per_side: int = 5) -> SampleRecords:
    """Samples from any supported source: the authors' CSV, our own CSV / Parquet, a recorded
    bag folder, or an authors'-simulator trial folder (``export.read_webots_folder``)."""
    path = Path(path)
    if path.is_dir():
        if (path / 'metadata.yaml').exists():
            return read_bag_records(path, run_name, size_m, tiles_per_side)
        if any(path.glob('webots_log_*.txt')):
            from swarm_analysis.core.export import read_webots_folder
            return read_webots_folder(path, run_name, size_m, tiles_per_side)
        raise FileNotFoundError(f"{path}: a folder, neither a bag nor an authors' trial "
                                'folder (webots_log_<i>.txt)')
    if not path.exists():
        raise FileNotFoundError(f'{path}: no such file')
    if path.suffix == '.parquet':
        return read_records(path, size_m, tiles_per_side)
    header = pd.read_csv(path, nrows=0).columns
    if 'ROV Number' in header:
        return read_real_csv(path, run_name, size_m, tiles_per_side)
    if 'run_name' in header or 'run' in header:
        return read_records(path, size_m, tiles_per_side)
    raise ValueError(f'{path}: neither the real-swarm CSV nor our sample-record layout '
                     f'(header: {list(header)[:8]})')


def read_bag_records(path: str | Path, run_name: str | None = None, size_m: float = 1.0,
                     tiles_per_side: int = 5) -> SampleRecords:
    """The vibration samples of a recorded live trial (see the module docstring)."""
    import re

    from swarm_analysis.core.bagio import read_messages

    path = Path(path)
    state_re = re.compile(r'^/robot_(\d+)/state$')
    pose_re = re.compile(r'^/robot_(\d+)/pose_(gt|tracked)$')
    poses: dict[tuple[int, str], list] = {}
    states: dict[int, list] = {}
    try:
        messages = list(read_messages(path))
    except Exception as exc:  # rosbags raises its own errors, and KeyError on bad metadata
        raise ValueError(f'{path}: not a readable rosbag2 folder ({type(exc).__name__}: '
                         f'{exc})') from exc
    for rec in messages:
        m = state_re.match(rec.topic)
        if m:
            states.setdefault(int(m.group(1)), []).append(rec.message)
            continue
        m = pose_re.match(rec.topic)
        if m:
            st = rec.message.header.stamp
            p = rec.message.pose.position
            poses.setdefault((int(m.group(1)), m.group(2)), []).append(
                (st.sec + st.nanosec * 1e-9, p.x, p.y))
    cols: dict[str, list] = {k: [] for k in ('robot', 't', 'x', 'y', 'energy', 'obs', 'alpha',
                                             'beta', 'belief')}
    for rid, seq in sorted(states.items()):
        track = poses.get((rid, 'gt')) or poses.get((rid, 'tracked'))
        if not track:
            raise ValueError(f'{path}: robot {rid} has states but no /robot_{rid}/pose_gt '
                             'or pose_tracked: its samples have no position')
        track = np.array(sorted(track))
        prev_n, prev_pos = 0, 0
        for s in seq:
            if s.own_observations <= prev_n:
                continue
            t = s.header.stamp.sec + s.header.stamp.nanosec * 1e-9
            k = int(np.clip(np.searchsorted(track[:, 0], t, side='right') - 1, 0,
                            len(track) - 1))
            # two windows may complete within one control step (one state for both): each
            # observation is a sample, at that state's time and pose, its ones first
            n_new = s.own_observations - prev_n
            ones = s.own_positive - prev_pos
            for j in range(n_new):
                cols['robot'].append(rid)
                cols['t'].append(t)
                cols['x'].append(track[k, 1])
                cols['y'].append(track[k, 2])
                cols['energy'].append(s.last_energy if j == n_new - 1 else np.nan)
                cols['obs'].append(1 if j < ones else 0)
                cols['alpha'].append(s.alpha)
                cols['beta'].append(s.beta)
                cols['belief'].append(s.belief)
            prev_n, prev_pos = s.own_observations, s.own_positive
    if not cols['t']:
        raise ValueError(f'{path}: no robot states with observations in this bag')
    return SampleRecords.from_columns(
        robot=np.array(cols['robot'], dtype=np.int32), t=np.array(cols['t']),
        x=np.array(cols['x']), y=np.array(cols['y']), energy=np.array(cols['energy']),
        obs=np.array(cols['obs'], dtype=np.int8), alpha=np.array(cols['alpha']),
        beta=np.array(cols['beta']), belief=np.array(cols['belief']),
        run_names=(run_name or path.name,), size_m=size_m, tiles_per_side=tiles_per_side)


def read_world(path: str | Path, tiles_per_side: int = 5) -> np.ndarray:
    """world.txt -> bool grid ``[row, col]`` of vibrating tiles (``arena.load_world``)."""
    return load_world(path, ArenaParams(tiles_per_side=tiles_per_side,
                                        size_m=0.2 * tiles_per_side))


def vibrating(records: SampleRecords, world: np.ndarray) -> np.ndarray:
    """Bool per sample: whether its tile (col, row) vibrates in ``world`` [row, col]."""
    world = np.asarray(world, dtype=bool)
    n = records.tiles_per_side
    if world.shape != (n, n):
        raise ValueError(f'world of shape {world.shape} does not fit a {n} x {n} arena')
    return world[records.row.astype(np.int64), records.col.astype(np.int64)]


def records_summary(records: SampleRecords) -> dict[str, Any]:
    """Counts for reports: samples, runs, robots."""
    return {'n_samples': len(records), 'runs': list(records.run_names),
            'robots': sorted(int(r) for r in np.unique(records.robot))}


def json_safe(obj: Any) -> Any:
    """``obj`` with NaN / inf floats as None and numpy scalars as Python ones (strict JSON)."""
    if isinstance(obj, dict):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_safe(obj.tolist())
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj) if np.isfinite(obj) else None
    return obj
