"""The arena: a square surface of square tiles, some of which vibrate.

Coordinates are metres with the origin at one corner, x to the right, y up; headings are
radians counter-clockwise from +x. Tiles are indexed ``(col, row)`` with
``col = floor(x / tile_m)`` and ``row = tiles - 1 - floor(y / tile_m)``: rows count from the edge
where y is largest, which is the convention of the authors' ``world.txt`` files (see
shared/data/real-calibration/README.md). A pattern is a bool array ``(tiles, tiles)`` indexed
``[row, col]`` (True = vibrating), or its row-major flattening ``row * tiles + col``.

Pattern difficulty, as the authors measure it (their analysis code, re-derived here):

- ``morans_i``: Moran's I of the 0/1 grid with rook (4-neighbour) binary weights,
  ``I = (N / W) * sum_ij w_ij z_i z_j / sum_i z_i^2``, z = x - mean(x).
- ``pattern_entropy``: normalised cluster-size entropy of the vibrating tiles: label the
  4-connected clusters, ``H = -sum_c (n_c / K) log2(n_c / K)`` over clusters of n_c tiles,
  K = number of vibrating tiles, and return ``1 - H / log2(K)``: 0 when every vibrating tile is
  isolated, 1 when they form one cluster. (The authors hard-code K = 48 for a 10 x 10 grid at
  f = 0.48; here K is the pattern's own count.)
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from pathlib import Path
from typing import ClassVar

import numpy as np
from scipy import ndimage

from swarm_robot.core.params import ParamSpec, Validated


@dataclass(frozen=True)
class ArenaParams(Validated):
    """Square arena of ``tiles_per_side`` x ``tiles_per_side`` square tiles.

    Give any two of ``size_m``, ``tiles_per_side`` and ``tile_m``: ``tile_m`` defaults to
    ``size_m / tiles_per_side``; if given it must agree with the other two.
    """

    size_m: float = 1.0
    tiles_per_side: int = 5
    tile_m: float | None = None

    SPECS: ClassVar[dict[str, ParamSpec]] = {
        'size_m': ParamSpec('float', 0.05, 100.0, description='side of the square arena, m'),
        'tiles_per_side': ParamSpec('int', 1, 1000, description='tiles along a side'),
        'tile_m': ParamSpec('float', 0.0, 100.0, lo_open=True, optional=True,
                            description='side of a tile, m (default size_m / tiles_per_side)'),
    }

    def _check_together(self):
        derived = self.size_m / self.tiles_per_side
        if self.tile_m is None:
            object.__setattr__(self, 'tile_m', derived)
        elif not math.isclose(self.tile_m, derived, rel_tol=1e-9):
            raise ValueError(f'tile_m={self.tile_m} is out of range: must equal size_m / '
                             f'tiles_per_side = {derived}')

    @property
    def n_tiles(self) -> int:
        """Number of tiles."""
        return self.tiles_per_side * self.tiles_per_side


def tile_index(x, y, arena: ArenaParams = ArenaParams()):
    """Return ``(col, row)`` int arrays of the tile under each point (clipped to the grid)."""
    k = arena.tiles_per_side
    col = np.clip(np.floor(np.asarray(x) / arena.tile_m), 0, k - 1).astype(np.int64)
    row = (k - 1) - np.clip(np.floor(np.asarray(y) / arena.tile_m), 0, k - 1).astype(np.int64)
    return col, row


def flat_tile_index(x, y, arena: ArenaParams = ArenaParams()) -> np.ndarray:
    """Row-major flat tile index ``row * tiles + col`` of each point."""
    col, row = tile_index(x, y, arena)
    return row * arena.tiles_per_side + col


def tile_center(col, row, arena: ArenaParams = ArenaParams()):
    """Centre ``(x, y)`` in metres of tile ``(col, row)``."""
    k = arena.tiles_per_side
    x = (np.asarray(col) + 0.5) * arena.tile_m
    y = (k - 1 - np.asarray(row) + 0.5) * arena.tile_m
    return x, y


def n_vibrating_for(fill: float, arena: ArenaParams = ArenaParams()) -> int:
    """Number of vibrating tiles for fill ratio ``fill``: ``round(fill * n_tiles)``.

    Python's ``round`` (half to even) is used, so f = 0.5 on 25 tiles gives 12.
    """
    if not (0.0 <= fill <= 1.0):
        raise ValueError(f'fill={fill} is out of range: must be in [0, 1]')
    return int(round(fill * arena.n_tiles))


def random_pattern(fill: float, rng: np.random.Generator,
                   arena: ArenaParams = ArenaParams()) -> np.ndarray:
    """A pattern with exactly ``round(fill * n_tiles)`` vibrating tiles, drawn from ``rng``.

    Returns a bool array ``(tiles, tiles)`` indexed ``[row, col]``.
    """
    k = n_vibrating_for(fill, arena)
    flat = np.zeros(arena.n_tiles, dtype=bool)
    flat[rng.permutation(arena.n_tiles)[:k]] = True
    return flat.reshape(arena.tiles_per_side, arena.tiles_per_side)


def load_world(path, arena: ArenaParams = ArenaParams()) -> np.ndarray:
    """Read a ``world.txt``: one ``column,row`` of a vibrating tile a line, ``#`` comments.

    Returns the bool pattern ``(tiles, tiles)`` indexed ``[row, col]``. The whole file is
    checked: a line that is not two integers in range, a tile listed twice, or a last line
    without its line end (a file cut inside it) is a ValueError naming the line.
    """
    k = arena.tiles_per_side
    pattern = np.zeros((k, k), dtype=bool)
    text = Path(path).read_text()
    lines = text.splitlines()
    if text and not text.endswith(('\n', '\r')) and lines[-1].split('#', 1)[0].strip():
        raise ValueError(f'{path}:{len(lines)}: the last line {lines[-1]!r} has no line end: '
                         'the file is cut inside it')
    first: dict[tuple[int, int], int] = {}
    for lineno, raw in enumerate(lines, start=1):
        line = raw.split('#', 1)[0].strip()
        if not line:
            continue
        parts = [p.strip() for p in line.split(',')]
        if len(parts) != 2:
            raise ValueError(f'{path}:{lineno}: expected "column,row", got {raw!r}')
        try:
            col, row = int(parts[0]), int(parts[1])
        except ValueError:
            raise ValueError(f'{path}:{lineno}: expected two integers, got {raw!r}') from None
        if not (0 <= col < k and 0 <= row < k):
            raise ValueError(f'{path}:{lineno}: tile ({col}, {row}) is out of range: column '
                             f'and row must be in [0, {k - 1}]')
        if (col, row) in first:
            raise ValueError(f'{path}:{lineno}: tile ({col}, {row}) is listed again (first on '
                             f'line {first[(col, row)]})')
        first[(col, row)] = lineno
        pattern[row, col] = True
    return pattern


def save_world(pattern: np.ndarray, path) -> None:
    """Write ``pattern`` in the ``world.txt`` format (``column,row`` lines, then ``# -1``)."""
    rows, cols = np.nonzero(np.asarray(pattern, dtype=bool))
    lines = [f'{c},{r}' for r, c in zip(rows.tolist(), cols.tolist())]
    Path(path).write_text('\n'.join(lines + ['# -1']) + '\n')


def _as_grid(pattern) -> np.ndarray:
    grid = np.asarray(pattern)
    if grid.ndim != 2:
        raise ValueError(f'pattern of shape {grid.shape} is not a 2-D tile grid')
    return grid


def morans_i(pattern) -> float:
    """Moran's I of a tile grid with rook binary weights (nan for a constant grid)."""
    grid = _as_grid(pattern).astype(float)
    z = grid - grid.mean()
    denom = float(np.sum(z * z))
    # sum over ordered neighbour pairs (each unordered pair twice) and the weight total W
    num = 2.0 * (np.sum(z[:, 1:] * z[:, :-1]) + np.sum(z[1:, :] * z[:-1, :]))
    n_rows, n_cols = grid.shape
    w = 2.0 * (n_rows * (n_cols - 1) + (n_rows - 1) * n_cols)
    if denom == 0.0 or w == 0.0:
        return float('nan')
    return float(grid.size / w * num / denom)


def cluster_sizes(pattern) -> np.ndarray:
    """Sizes of the 4-connected clusters of vibrating tiles, largest first."""
    labels, n = ndimage.label(_as_grid(pattern).astype(bool))
    return np.sort(np.bincount(labels.ravel(), minlength=n + 1)[1:])[::-1]


def pattern_entropy(pattern) -> float:
    """The authors' normalised cluster entropy ``1 - H / log2(K)`` (nan when K < 2)."""
    sizes = cluster_sizes(pattern)
    k = int(sizes.sum())
    if k < 2:
        return float('nan')
    share = sizes / k
    h = float(-np.sum(share * np.log2(share)))
    return 1.0 - h / math.log2(k)


def fill_ratio(pattern) -> float:
    """Share of vibrating tiles."""
    grid = _as_grid(pattern)
    return float(np.count_nonzero(grid) / grid.size)
