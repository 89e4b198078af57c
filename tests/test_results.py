"""A run's gaps and collisions from truth that each emulator publishes at its own rate and
phase: every pair of bodies is compared at the same instants, on one interpolated grid."""

from __future__ import annotations

import math

import pytest

from mainframe.results import gaps, on_grid
from vehicle_agent.car import LAB_CAR

NS = 1_000_000_000


def _drive(x0: float, vx: float, hz: float, phase_ns: int, seconds: float = 2.0,
           yaw: float = 0.0) -> list[tuple[int, float, float, float, float]]:
    """Samples of a body moving along x at `vx` [m/s], at `hz` from `phase_ns`."""
    step = round(NS / hz)
    return [(t, x0 + vx * t / NS, 0.0, yaw, abs(vx))
            for t in range(phase_ns, round(seconds * NS), step)]


def test_poses_are_interpolated_onto_the_grid_and_not_across_a_long_gap():
    samples = [(3_000_000, 0.0, 0.0, math.pi - 0.1, 0.0), (23_000_000, 0.2, 0.1, -math.pi + 0.1,
                                                          0.0)]
    grid = on_grid(samples)
    assert sorted(grid) == [1, 2]  # 10 and 20 ms
    x, y, yaw = grid[1]
    assert (x, y) == pytest.approx((0.07, 0.035))
    assert math.remainder(yaw - (math.pi - 0.03), math.tau) == pytest.approx(0.0)  # across ±π
    assert on_grid([(0, 0.0, 0.0, 0.0, 0.0), (200_000_000, 1.0, 0.0, 0.0, 0.0)]) == {}


@pytest.mark.parametrize("hz_a, hz_b, phase_b_ms", [(100, 100, 5), (50, 50, 10), (50, 100, 3)])
def test_a_head_on_collision_is_found_whatever_the_rates_and_phases(hz_a, hz_b, phase_b_ms):
    """Two cars 1 m apart closing at 0.6 m/s: they touch once, after ~1.5 s."""
    a = _drive(0.0, 0.3, hz_a, 0)
    b = _drive(1.0, -0.3, hz_b, phase_b_ms * 1_000_000, yaw=math.pi)
    min_gap, collisions = gaps({"car1": a, "car2": b})
    assert collisions == 1 and min_gap == 0.0


def test_the_minimum_gap_between_passing_cars_is_measured_at_common_instants():
    """Side by side, 0.2 m apart (centres), one at 50 Hz and the other at 100 Hz."""
    a = _drive(0.0, 0.4, 50, 7_000_000)
    b = [(t, x, 0.2, yaw, v) for t, x, _, yaw, v in _drive(0.0, 0.4, 100, 2_000_000)]
    min_gap, collisions = gaps({"car1": a, "car2": b})
    assert collisions == 0
    assert min_gap == pytest.approx(0.2 - LAB_CAR.width, abs=1e-9)
