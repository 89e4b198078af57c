"""The mainframe's safety monitor: collisions at once, sustained breaches after their hold."""

from __future__ import annotations

import math

from mainframe.monitor import SafetyMonitor

S = 1_000_000_000


def test_overlapping_bodies_are_a_collision_and_near_ones_are_not():
    m = SafetyMonitor()
    m.on_pose("1", 0, 0.0, 0.0, 0.0)
    m.on_pose("2", 0, 0.2, 0.0, 0.0)  # 0.1 m between bumpers
    assert m.check(0, ["1", "2"]) is None
    assert 0.09 < m.min_gap < 0.11
    m.on_pose("2", 0, 0.08, 0.02, math.radians(20))
    reason = m.check(0, ["1", "2"])
    assert reason is not None and "collision between car 1 and car 2" in reason


def test_tracking_error_must_last_a_second():
    m = SafetyMonitor()
    m.on_pose("1", 0, 0.0, 0.0, 0.0)
    m.on_tracking("1", 0.2, 0)
    assert m.check(int(0.5 * S), ["1"]) is None
    m.on_tracking("1", 0.05, int(0.6 * S))  # back within the limit: the clock restarts
    m.on_tracking("1", 0.2, int(0.7 * S))
    m.on_pose("1", int(1.6 * S), 0.0, 0.0, 0.0)
    assert m.check(int(1.6 * S), ["1"]) is None
    m.on_pose("1", int(1.8 * S), 0.0, 0.0, 0.0)
    reason = m.check(int(1.8 * S), ["1"])
    assert reason is not None and "tracking error" in reason


def test_a_stale_pose_must_last_two_seconds():
    m = SafetyMonitor()
    m.on_pose("1", 0, 0.0, 0.0, 0.0)
    assert m.check(int(0.4 * S), ["1"]) is None
    assert m.check(int(0.6 * S), ["1"]) is None  # stale, but not for 2 s yet
    assert m.check(int(2.5 * S), ["1"]) is None
    reason = m.check(int(2.7 * S), ["1"])
    assert reason is not None and "no fresh pose" in reason
    assert SafetyMonitor().check(0, ["9"]) is None  # never seen: the clock starts now


def test_a_clock_offset_must_last_a_second_and_either_sign_counts():
    m = SafetyMonitor()
    m.on_clock("cars", int(60e6), 0)
    assert m.check(int(0.9 * S), []) is None
    m.on_clock("cars", int(10e6), int(0.95 * S))  # back within 50 ms: the clock restarts
    m.on_clock("cars", int(-70e6), int(1.0 * S))
    assert m.check(int(1.9 * S), []) is None
    reason = m.check(int(2.0 * S), [])
    assert reason is not None and "host cars: clock -70.0 ms" in reason and "50 ms" in reason
    assert m.clock_ms == {"cars": -70.0}


def test_poses_from_different_times_are_not_compared():
    """After a hang the poses come in a burst: one car's newest pose and the other's from a
    second ago may overlap where the cars never did."""
    m = SafetyMonitor()
    m.on_pose("1", 0, 0.0, 0.0, 0.0)  # car 1 a second ago
    m.on_pose("2", S, 0.08, 0.0, 0.0)  # car 2 now, where car 1 was
    assert m.check(S, ["1", "2"]) is None
    m.on_pose("1", S + 20_000_000, 0.05, 0.0, 0.0)  # car 1 now: they do touch
    assert "collision" in (m.check(S, ["1", "2"]) or "")
