"""IDM: free road, equilibrium gap, safe edges, a platoon that never collides."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from mainframe.idm import TESTBED, IdmParams, acceleration, desired_gap, equilibrium_gap


def test_free_road() -> None:
    assert acceleration(0.0) == pytest.approx(TESTBED.a)  # full throttle from standstill
    assert acceleration(TESTBED.v0) == pytest.approx(0.0)  # holds the desired speed
    assert acceleration(0.6) < 0.0  # slows down above it
    v = 0.25
    assert acceleration(v) == pytest.approx(0.45 * (1.0 - (0.25 / 0.5) ** 4))
    assert acceleration(v, math.inf, 0.0) == acceleration(v)  # no leader is a free road


def test_free_road_run_up_reaches_v0() -> None:
    v, dt = 0.0, 0.01  # [m/s], [s]
    for _ in range(3000):
        v += acceleration(v) * dt
    assert v == pytest.approx(TESTBED.v0, abs=1e-3)


@pytest.mark.parametrize("v", [0.0, 0.1, 0.25, 0.4, 0.49])
def test_equilibrium_gap_holds_speed(v: float) -> None:
    gap = equilibrium_gap(v)
    assert acceleration(v, gap, v) == pytest.approx(0.0, abs=1e-12)
    assert acceleration(v, gap * 1.1, v) > 0.0
    if v > 0.0:
        assert acceleration(v, gap * 0.9, v) < 0.0
    else:
        assert acceleration(v, gap * 0.9, v) == 0.0  # too close at standstill: wait


def test_equilibrium_at_standstill_is_s0() -> None:
    assert equilibrium_gap(0.0) == pytest.approx(TESTBED.s0)
    assert desired_gap(0.3, 0.0) == pytest.approx(0.07 + 0.3)
    assert equilibrium_gap(TESTBED.v0) == math.inf


def test_safe_at_zero_gap() -> None:
    assert acceleration(0.4, 0.0, 0.0) == -TESTBED.brake_max
    assert acceleration(0.4, -0.05, 0.0) == -TESTBED.brake_max
    assert acceleration(0.4, 1e-12, 0.0) == -TESTBED.brake_max
    assert acceleration(0.0, 0.0, 0.0) == 0.0  # at standstill: hold, never reverse
    assert acceleration(0.0, 0.01, 0.0) == 0.0


@given(v=st.floats(0.0, 2.0), gap=st.floats(-1.0, 100.0), v_lead=st.floats(0.0, 2.0))
def test_bounded(v: float, gap: float, v_lead: float) -> None:
    acc = acceleration(v, gap, v_lead)
    assert -TESTBED.brake_max <= acc <= TESTBED.a
    assert math.isfinite(acc)


def test_bad_parameters_refused() -> None:
    with pytest.raises(ValueError, match="v0"):
        IdmParams(v0=0.0)


def test_platoon_never_collides() -> None:
    """Eight cars at 0.4 m/s; the leader brakes to a stop at b, waits, and leaves again."""
    p = TESTBED
    n, dt = 8, 0.01  # cars, [s]
    x = [-(k * (equilibrium_gap(0.4) + p.length)) for k in range(n)]  # front bumpers [m]
    v = [0.4] * n
    min_gap = math.inf
    for step in range(int(60.0 / dt)):
        t = step * dt
        acc = [0.0] * n
        acc[0] = -p.b if 5.0 <= t < 6.0 else (0.0 if t < 12.0 else acceleration(v[0]))
        if 6.0 <= t < 12.0:
            acc[0] = -p.brake_max  # stand still (clamped at 0 below)
        for k in range(1, n):
            gap = x[k - 1] - p.length - x[k]
            min_gap = min(min_gap, gap)
            acc[k] = acceleration(v[k], gap, v[k - 1], p)
        for k in range(n):
            v[k] = max(v[k] + acc[k] * dt, 0.0)
            x[k] += v[k] * dt
    assert min_gap > 0.5 * p.s0
    assert all(vk > 0.3 for vk in v)  # the platoon got going again
