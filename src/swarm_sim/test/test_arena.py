"""Arena geometry, patterns and the authors' pattern-difficulty measures."""

import math

import numpy as np
import pytest

from swarm_analysis.core.data import real_calibration_dir
from swarm_sim.core.arena import (
    ArenaParams,
    cluster_sizes,
    fill_ratio,
    load_world,
    morans_i,
    pattern_entropy,
    random_pattern,
    save_world,
    tile_center,
    tile_index,
)

WORLD_TXT = real_calibration_dir() / 'world.txt'


def test_tile_index_follows_world_txt_convention():
    # README: (x, y) lies on (column, row) = (floor(x / 0.2), 4 - floor(y / 0.2))
    col, row = tile_index(np.array([0.01, 0.25, 0.99, 1.0]), np.array([0.01, 0.95, 0.5, 1.0]))
    assert col.tolist() == [0, 1, 4, 4]
    assert row.tolist() == [4, 0, 2, 0]
    x, y = tile_center(1, 0)
    assert (x, y) == pytest.approx((0.3, 0.9))


def test_arena_params_three_ways_and_validation():
    assert ArenaParams().tile_m == pytest.approx(0.2)
    assert ArenaParams(2.0, 10, 0.2).tile_m == 0.2
    with pytest.raises(ValueError, match='tile_m=0.3 is out of range'):
        ArenaParams(1.0, 5, 0.3)
    with pytest.raises(ValueError, match='tiles_per_side=0'):
        ArenaParams(1.0, 0)


def test_load_real_world_file():
    p = load_world(WORLD_TXT)
    assert p.shape == (5, 5) and p.sum() == 12 and fill_ratio(p) == pytest.approx(0.48)
    # first line "1,0": column 1, row 0 (the top row, largest y)
    assert p[0, 1] and not p[0, 0]


def test_save_load_roundtrip(tmp_path):
    p = random_pattern(0.48, np.random.default_rng(3))
    save_world(p, tmp_path / 'w.txt')
    assert np.array_equal(load_world(tmp_path / 'w.txt'), p)
    (tmp_path / 'bad.txt').write_text('7,1\n')
    with pytest.raises(ValueError, match='out of range'):
        load_world(tmp_path / 'bad.txt')


@pytest.mark.parametrize('text,line,message', [
    ('1,0\n3,0\n0,\n', 3, 'expected two integers'),        # a row cut after its comma
    ('1,0\n3,0\n0,1', 3, 'has no line end'),               # cut inside the last line
    ('1,0\n3,1\n1,0\n', 3, r'listed again \(first on line 1\)'),
    ('1,0\n# a comment\n2\n', 3, 'expected "column,row"'),
    ('1,0\nx,1\n', 2, 'expected two integers'),
])
def test_a_cut_or_inconsistent_world_file_names_the_line(tmp_path, text, line, message):
    path = tmp_path / 'world.txt'
    path.write_text(text)
    with pytest.raises(ValueError, match=rf'world\.txt:{line}: .*{message}'):
        load_world(path)


def test_every_prefix_of_the_real_world_file_cut_inside_a_line_is_refused(tmp_path):
    text = WORLD_TXT.read_text()
    for cut in range(1, len(text)):
        if text[cut - 1] == '\n' or text[cut - 1:].startswith(('#', ' ')) or \
                text[:cut].rsplit('\n', 1)[-1].startswith('#'):
            continue  # a cut at a line end or inside the trailing comment loses nothing
        (tmp_path / 'w.txt').write_text(text[:cut])
        with pytest.raises(ValueError):
            load_world(tmp_path / 'w.txt')


@pytest.mark.parametrize('fill,k', [(0.44, 11), (0.48, 12), (0.52, 13), (0.56, 14), (0.0, 0),
                                    (1.0, 25)])
def test_random_pattern_exact_count(fill, k):
    rng = np.random.default_rng(0)
    for _ in range(20):
        assert random_pattern(fill, rng).sum() == k


def test_random_pattern_uses_every_tile():
    rng = np.random.default_rng(1)
    counts = sum(random_pattern(0.48, rng).astype(int) for _ in range(2000))
    # each tile vibrates with probability 12/25; 2000 draws: sd = sqrt(2000 * .48 * .52) = 22
    assert np.all(np.abs(counts - 960) < 5 * 22.4)


def _morans_loop(grid):
    g = np.asarray(grid, float)
    n_r, n_c = g.shape
    z = g - g.mean()
    num = w = 0.0
    for i in range(n_r):
        for j in range(n_c):
            for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1)):
                a, b = i + di, j + dj
                if 0 <= a < n_r and 0 <= b < n_c:
                    num += z[i, j] * z[a, b]
                    w += 1
    return g.size / w * num / float((z * z).sum())


def test_morans_i_hand_values():
    assert morans_i([[1, 0], [0, 1]]) == pytest.approx(-1.0)   # checkerboard
    assert morans_i([[1, 1], [0, 0]]) == pytest.approx(0.0)    # stripes: 4 equal, 4 opposite
    assert math.isnan(morans_i(np.zeros((5, 5))))


def test_morans_i_matches_loop_definition():
    rng = np.random.default_rng(5)
    for _ in range(20):
        p = random_pattern(0.48, rng)
        assert morans_i(p) == pytest.approx(_morans_loop(p), rel=1e-12)


def test_pattern_entropy_hand_values():
    isolated = np.array([[1, 0, 1], [0, 1, 0], [1, 0, 1]])
    assert pattern_entropy(isolated) == pytest.approx(0.0)
    block = np.zeros((5, 5))
    block[:2, :3] = 1
    assert pattern_entropy(block) == pytest.approx(1.0)
    two_pairs = np.array([[1, 1, 0, 0], [0, 0, 0, 0], [0, 0, 1, 1]])
    # clusters 2 + 2 of K = 4: H = 1 bit, log2(4) = 2 -> 1 - 1/2
    assert pattern_entropy(two_pairs) == pytest.approx(0.5)
    assert cluster_sizes(two_pairs).tolist() == [2, 2]
    assert math.isnan(pattern_entropy(np.eye(3)[:1]))  # K = 1
