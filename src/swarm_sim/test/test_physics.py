"""Kinematics, contact and ToF against closed forms and a brute-force ray cast."""

import math

import numpy as np
import pytest

from swarm_sim.core.arena import ArenaParams
from swarm_sim.core.kinematics import (
    Bodies,
    BodyParams,
    draw_start_poses,
    drive,
    min_pair_distance,
    PairCandidates,
)
from swarm_sim.core.tof import read_tof, ToFParams

ARENA = ArenaParams()
BODY = BodyParams()


def _bodies(x, y, h, r_v=1.0, r_a=0.0, n_trials=1):
    n = len(x)
    return Bodies.new(n_trials, n // n_trials, x, y, h, np.full(n, r_v), np.full(n, r_a), BODY)


def test_straight_and_arc_match_closed_form():
    b = _bodies([0.5], [0.5], [0.3])
    for _ in range(100):
        drive(b, np.array([0.05]), np.array([0.0]), 0.01, ARENA, BODY)
    assert b.x[0] == pytest.approx(0.5 + 0.05 * math.cos(0.3), abs=1e-12)
    assert b.y[0] == pytest.approx(0.5 + 0.05 * math.sin(0.3), abs=1e-12)
    # constant (v, omega): circle of radius v / omega
    v, w, t = 0.04, 0.8, 2.0
    b = _bodies([0.5], [0.5], [0.0])
    for _ in range(40):
        drive(b, np.array([v]), np.array([w]), t / 40, ARENA, BODY)
    assert b.x[0] == pytest.approx(0.5 + v / w * math.sin(w * t), abs=1e-9)
    assert b.y[0] == pytest.approx(0.5 + v / w * (1 - math.cos(w * t)), abs=1e-9)


def test_motor_offsets_scale_wheels():
    # r_v = 1.02, r_a = 0.1: wheels v -+ w b/2 scaled by r_v (1 -+ r_a)
    r_v, r_a, b_ = 1.02, 0.1, BODY.wheel_base_m
    v, w = 0.05, 0.0
    vl, vr = (v - w * b_ / 2) * r_v * (1 - r_a), (v + w * b_ / 2) * r_v * (1 + r_a)
    exp_v, exp_w = (vl + vr) / 2, (vr - vl) / b_
    b = _bodies([0.5], [0.5], [0.0], r_v, r_a)
    dt = 1e-3
    drive(b, np.array([v]), np.array([w]), dt, ARENA, BODY)
    assert b.heading[0] == pytest.approx(exp_w * dt, rel=1e-12)
    assert math.hypot(b.x[0] - 0.5, b.y[0] - 0.5) == pytest.approx(exp_v * dt, rel=1e-6)


def test_no_overlap_long_crowded_run():
    rng = np.random.default_rng(7)
    T, R = 3, 20
    xs, ys, hs = zip(*(draw_start_poses(rng, R, ARENA, BODY) for _ in range(T)))
    b = Bodies.new(T, R, np.concatenate(xs), np.concatenate(ys), np.concatenate(hs),
                   rng.uniform(0.95, 1.05, T * R), rng.uniform(-0.125, 0.125, T * R), BODY)
    pairs = PairCandidates(T, R, 2 * BODY.radius_m, 0.02)
    r = BODY.radius_m
    worst = math.inf
    blocked_seen = 0
    for _ in range(4000):
        v = rng.uniform(0.0, 0.06, T * R)
        w = rng.choice([0.0, 0.0, 4.0, -4.0], T * R)
        pairs.update(b.x, b.y)
        blocked_seen += drive(b, v, w, 0.05, ARENA, BODY, pairs).sum()
        worst = min(worst, min_pair_distance(b.x, b.y, T, R))
        assert b.x.min() >= r and b.x.max() <= 1 - r
        assert b.y.min() >= r and b.y.max() <= 1 - r
    assert worst >= 2 * r - 1e-12
    assert blocked_seen > 0          # the test did make robots touch


# --- ToF against a brute-force ray cast --------------------------------------------------

def _ray_box(px, py, dx, dy, size):
    ts = []
    for p, d in ((px, dx), (py, dy)):
        if d > 1e-15:
            ts.append((size - p) / d)
        elif d < -1e-15:
            ts.append(-p / d)
    return min(ts)


def _ray_disc(px, py, dx, dy, cx, cy, r):
    fx, fy = px - cx, py - cy
    b = fx * dx + fy * dy
    c = fx * fx + fy * fy - r * r
    if c <= 0:
        return 0.0
    disc = b * b - c
    if disc < 0:
        return math.inf
    t = -b - math.sqrt(disc)
    return t if t >= 0 else math.inf


def _brute(x, y, h, k, p: ToFParams, n_rays=2001):
    out = []
    sx, sy = x[k] + p.offset_m * math.cos(h[k]), y[k] + p.offset_m * math.sin(h[k])
    half = math.radians(p.fov_deg) / 2
    for a in p.angles_deg:
        best = math.inf
        for phi in h[k] + math.radians(a) + np.linspace(-half, half, n_rays):
            dx, dy = math.cos(phi), math.sin(phi)
            t = _ray_box(sx, sy, dx, dy, 1.0)
            for j in range(len(x)):
                if j != k:
                    t = min(t, _ray_disc(sx, sy, dx, dy, x[j], y[j], BODY.radius_m))
            best = min(best, t)
        out.append(best * 1000 if best <= p.max_range_m else math.inf)
    return out


def test_tof_matches_brute_force_ray_cast():
    rng = np.random.default_rng(11)
    p = ToFParams()
    n_checked = n_robot_hits = 0
    for scene in range(25):
        R = int(rng.integers(2, 9))
        x, y, h = draw_start_poses(rng, R, ARENA, BODY)
        if scene % 3 == 0:           # pile robots together so they see each other
            x = 0.5 + (x - 0.5) * 0.25
            y = 0.5 + (y - 0.5) * 0.25
            if min_pair_distance(x, y, 1, R) < 2 * BODY.radius_m:
                continue
        got = read_tof(x, y, h, 1, R, ARENA, p, BODY.radius_m)
        for k in range(R):
            exp = _brute(x, y, h, k, p)
            walls_only = _brute(x[k:k + 1], y[k:k + 1], h[k:k + 1], 0, p)
            n_robot_hits += sum(e < w - 1e-6 for e, w in zip(exp, walls_only))
            for g, e in zip(got[k], exp):
                if math.isinf(e) or math.isinf(g):
                    assert math.isinf(e) == math.isinf(g) or abs(min(e, g) - 1000) < 0.1
                else:
                    # the ray fan samples the cone every 27/2000 deg: error < 0.05 mm here
                    assert g <= e + 1e-9 and e - g < 0.05
                n_checked += 1
    assert n_checked > 100 and n_robot_hits > 10


def test_tof_cutoff_equals_full_below_cutoff():
    rng = np.random.default_rng(2)
    T, R = 40, 6
    p = ToFParams()
    xs, ys, hs = zip(*(draw_start_poses(rng, R, ARENA, BODY) for _ in range(T)))
    x, y, h = map(np.concatenate, (xs, ys, hs))
    full = read_tof(x, y, h, T, R, ARENA, p, BODY.radius_m)
    for cut in (0.05, 0.1):
        pc = PairCandidates(T, R, BODY.radius_m + p.offset_m + cut)
        pc.update(x, y)
        part = read_tof(x, y, h, T, R, ARENA, p, BODY.radius_m, pairs=(pc.pi, pc.pj),
                        cutoff_m=cut)
        exp = np.where(full < cut * 1000, full, np.inf)
        assert np.array_equal(part, exp)
        assert np.isfinite(part).sum() > 10


def test_tof_noise_is_bounded_and_seeded():
    from swarm_robot.core.rng import Streams
    p = ToFParams(noise_sd_mm=5.0)
    x, y, h = np.array([0.2]), np.array([0.5]), np.array([math.pi])
    clean = read_tof(x, y, h, 1, 1, ARENA, ToFParams(), BODY.radius_m)
    a = [read_tof(x, y, h, 1, 1, ARENA, p, BODY.radius_m, streams=s)
         for s in (Streams.from_seed(4, 1), Streams.from_seed(4, 1))]
    assert np.array_equal(a[0], a[1])
    assert np.all(np.abs(a[0] - clean) <= 15.0 + 1e-9)
    assert not np.array_equal(a[0], clean)
