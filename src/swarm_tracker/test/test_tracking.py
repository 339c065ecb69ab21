"""Tracking continuity: age, jump rejection, re-acquisition; frame statistics; health."""

import math

import pytest

from swarm_tracker.core.config import TrackingParams
from swarm_tracker.core.tracking import (
    health,
    LEVEL_ERROR,
    LEVEL_OK,
    LEVEL_STALE,
    LEVEL_WARN,
    Measurement,
    PoseTracker,
    TrackerStats,
)

# continuity on its own: a first read is a track at once (confirmation: test_confirmation.py)
P = TrackingParams(max_speed_mps=0.3, jump_tolerance_m=0.01, max_age_s=1.0, reacquire_frames=3,
                   confirm_frames=1)


def m(robot, x, y, yaw=0.0):
    return Measurement(robot, 10 + robot, x, y, yaw)


def test_accepts_within_the_speed_bound_and_rejects_a_jump():
    tr = PoseTracker([1, 2], P)
    tr.update(0.0, {1: m(1, 0.5, 0.5)})
    # 0.1 s at 0.3 m/s + 0.01 m slack = 0.04 m allowed; 0.039 m is fine
    poses = tr.update(0.1, {1: m(1, 0.539, 0.5)})
    assert poses[0].x == pytest.approx(0.539) and poses[0].detected
    # 0.05 m in 0.1 s is a jump: rejected, counted, the old pose is kept with its age
    poses = tr.update(0.2, {1: m(1, 0.589 + 0.01, 0.5)})
    assert tr.rejected_jumps == 1 and tr.rejected_of(1) == 1
    assert poses[0].x == pytest.approx(0.539)
    assert not poses[0].detected and poses[0].age_s == pytest.approx(0.1)


def test_allowed_distance_grows_with_the_time_unseen():
    tr = PoseTracker([1], P)
    tr.update(0.0, {1: m(1, 0.1, 0.1)})
    tr.update(0.5, {})
    # after 0.9 s: 0.3 * 0.9 + 0.01 = 0.28 m allowed
    poses = tr.update(0.9, {1: m(1, 0.1, 0.37)})
    assert tr.rejected_jumps == 0 and poses[0].y == pytest.approx(0.37)


def test_reacquires_after_consistent_rejections():
    tr = PoseTracker([1], P)
    tr.update(0.0, {1: m(1, 0.2, 0.2)})
    for k in (1, 2):
        tr.update(0.1 * k, {1: m(1, 0.8, 0.8)})
    assert tr.rejected_jumps == 2
    poses = tr.update(0.3, {1: m(1, 0.8, 0.8)})   # third consistent frame: moved there
    assert tr.rejected_jumps == 2 and poses[0].x == pytest.approx(0.8) and poses[0].detected


def test_inconsistent_jumps_do_not_reacquire():
    tr = PoseTracker([1], P)
    tr.update(0.0, {1: m(1, 0.2, 0.2)})
    for k, x in enumerate((0.8, 0.5, 0.8, 0.5, 0.8), start=1):
        tr.update(0.01 * k, {1: m(1, x, 0.9)})
    assert tr.rejected_jumps == 5
    assert tr.poses(0.05)[0].x == pytest.approx(0.2)


def test_age_limit_stale_frames_and_unknown_robots():
    tr = PoseTracker([1, 2], P)
    tr.update(1.0, {1: m(1, 0.5, 0.5), 2: m(2, 0.1, 0.1), 9: m(9, 0.3, 0.3)})
    poses = tr.update(1.5, {2: m(2, 0.1, 0.1)})
    assert [(p.robot, p.detected, round(p.age_s, 6)) for p in poses] == [(1, False, 0.5),
                                                                         (2, True, 0.0)]
    assert [p.robot for p in tr.update(2.2, {2: m(2, 0.1, 0.1)})] == [2]   # robot 1: 1.2 s old
    tr.update(2.0, {1: m(1, 0.5, 0.5)})                                      # older frame
    assert tr.stale_frames == 1 and tr.last_seen(1)[1] == 1.0


def test_pose_carries_its_tile():
    tr = PoseTracker([3], P)
    (p,) = tr.update(0.0, {3: m(3, 0.45, 0.05, 1.0)})
    assert (p.column, p.row, p.on_arena, p.yaw) == (2, 4, True, 1.0)


def test_stats_rates_over_the_window():
    s = TrackerStats(window_s=1.0)
    assert math.isnan(s.frame_rate_hz()) and math.isnan(s.detection_rate())
    for k in range(11):                       # 10 Hz for 1 s; 4 of 5 robots seen
        s.add(0.1 * k, 4, 5, rejected=1 if k == 3 else 0)
    assert s.frame_rate_hz() == pytest.approx(10.0)
    assert s.detection_rate() == pytest.approx(0.8)
    assert s.rejected_total == 1 and s.frames == 11
    s.add(5.0, 5, 5)                          # old frames fall out of the window
    assert s.detection_rate() == 1.0 and math.isnan(s.frame_rate_hz())


def test_health_levels():
    s = TrackerStats()
    s.add(0.0, 1, 5)
    assert health(s, True, 10.0, 0.0)[0] == LEVEL_STALE
    assert health(s, True, 0.5, None)[0] == LEVEL_STALE
    assert health(s, False, 0.5, 0.0)[0] == LEVEL_ERROR
    assert health(s, True, 0.5, 0.0)[0] == LEVEL_WARN
    s.add(0.1, 5, 5)
    s.add(0.2, 5, 5)
    assert health(s, True, 0.5, 0.2) == (LEVEL_OK, 'tracking')
