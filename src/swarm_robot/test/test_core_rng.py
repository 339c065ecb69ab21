"""Streams: per-row sequences, purity of spawning, repeated rows; core stays ROS-free."""

import ast
from pathlib import Path

import numpy as np

from swarm_robot.core.rng import child_seed, occurrence_rank, spawn_generators, Streams

CORE = Path(__file__).resolve().parents[1] / 'swarm_robot' / 'core'


def test_row_sees_its_generator_sequence_whatever_the_batch():
    ref = spawn_generators(42, 3)[1].random(600)
    s = Streams.from_seed(42, 3, buffer=7)
    got = []
    for k in range(600):
        rows = [1] if k % 3 else [0, 1, 2]
        out = s.uniform(np.array(rows))
        got.append(out[rows.index(1)])
    np.testing.assert_array_equal(got, ref)


def test_spawn_generators_does_not_advance_a_seed_sequence():
    ss = child_seed(5, 2)
    a = spawn_generators(ss, 2)[1].random(3)
    b = spawn_generators(ss, 2)[1].random(3)
    np.testing.assert_array_equal(a, b)
    c = np.random.default_rng(np.random.SeedSequence(5).spawn(3)[2].spawn(2)[1]).random(3)
    np.testing.assert_array_equal(a, c)


def test_repeated_rows_get_successive_values():
    ref = spawn_generators(1, 2)[0].random(5)
    s = Streams.from_seed(1, 2, buffer=2)
    out = s.uniform(np.array([0, 1, 0, 0]))
    np.testing.assert_array_equal(out[[0, 2, 3]], ref[:3])
    np.testing.assert_array_equal(s.uniform(np.array([0, 0])), ref[3:5])
    assert occurrence_rank([4, 2, 4, 4, 2]).tolist() == [0, 0, 1, 2, 1]


def test_scalar_row_and_mask():
    s = Streams.from_seed(3, 2)
    assert s.uniform(np.int64(1)).shape == (1,)
    assert s.uniform(np.array([True, False])).shape == (1,)


def test_core_never_imports_ros():
    for path in sorted(CORE.glob('*.py')):
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            for name in names:
                assert name.split('.')[0] not in ('rclpy', 'swarm_msgs'), (path.name, name)
