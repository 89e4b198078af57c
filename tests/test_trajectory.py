"""The cubic trajectory type, its inverse and the unconstrained optimum (ALGORITHM.md §1)."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from helpers import examples
from mainframe.trajectory import (
    Trajectory,
    cubic,
    cubic_root,
    increasing_root,
    optimal_coefficients,
    unconstrained,
)

lengths = st.floats(0.5, 200.0)
speeds = st.floats(0.05, 40.0)
durations = st.floats(0.5, 60.0)


@given(lengths, speeds, st.floats(-100.0, 100.0), durations)
def test_unconstrained_meets_the_boundary_conditions(dist: float, v0: float, t0: float, tt: float):
    traj = unconstrained(dist, v0, t0, tt)
    assert traj.position(t0) == pytest.approx(0.0, abs=1e-12)
    assert traj.velocity(t0) == v0
    assert traj.position(t0 + tt) == pytest.approx(dist, rel=1e-9, abs=1e-9)
    assert traj.acceleration(t0 + tt) == pytest.approx(0.0, abs=1e-9 * (1 + abs(traj.b)))
    assert traj.T == pytest.approx(tt)


@given(lengths, speeds, durations)
def test_coefficients_and_closed_forms_match_algorithm_md(dist: float, v0: float, tt: float):
    a, b = optimal_coefficients(dist, v0, tt)
    assert b == pytest.approx(3 * (dist - v0 * tt) / (2 * tt**2), rel=1e-12, abs=1e-15)
    assert a == pytest.approx(-b / (3 * tt), rel=1e-12, abs=1e-15)
    traj = unconstrained(dist, v0, 0.0, tt)
    scale = 1 + abs(dist / tt) + v0
    assert traj.acceleration(0.0) == pytest.approx(3 * (dist - v0 * tt) / tt**2, abs=1e-9 * scale)
    assert traj.velocity(tt) == pytest.approx(3 * dist / (2 * tt) - v0 / 2, abs=1e-9 * scale)


def test_velocity_and_acceleration_are_derivatives():
    traj = Trajectory(2.0, 14.0, -0.0007, 0.011, 0.35, 0.2)
    h = 1e-5
    for t in (2.0, 5.5, 9.1, 14.0):
        dp = (traj.position(t + h) - traj.position(t - h)) / (2 * h)
        dv = (traj.velocity(t + h) - traj.velocity(t - h)) / (2 * h)
        assert traj.velocity(t) == pytest.approx(dp, rel=1e-8)
        assert traj.acceleration(t) == pytest.approx(dv, rel=1e-6)


@given(lengths, st.floats(0.3, 30.0), st.floats(0.0, 1.0), st.floats(0.0, 1.0))
def test_time_at_inverts_position(dist: float, v0: float, frac_t: float, where: float):
    # T between the constant-speed time and the time that ends at v0/4: v stays > 0
    tt = dist / v0 * (1 + 0.8 * frac_t)
    traj = unconstrained(dist, v0, 3.0, tt)
    assert traj.speed_range()[0] > 0
    t = 3.0 + where * tt
    assert traj.time_at(traj.position(t)) == pytest.approx(t, abs=1e-9 * (1 + tt))


def test_time_at_end_points_and_range():
    traj = unconstrained(5.3, 0.4, 1.0, 12.0)
    assert traj.time_at(0.0) == 1.0
    assert traj.time_at(5.3) == pytest.approx(13.0, abs=1e-9)
    with pytest.raises(ValueError, match="outside"):
        traj.time_at(5.4)
    with pytest.raises(ValueError, match="outside"):
        traj.time_at(-0.1)


def test_trajectory_needs_tf_after_t0():
    with pytest.raises(ValueError, match="after"):
        Trajectory(1.0, 1.0, 0.0, 0.0, 1.0, 0.0)


@given(st.floats(-2, 2), st.floats(-2, 2), st.floats(-2, 2), st.floats(-2, 2))
def test_cubic_root_finds_a_root_in_a_sign_changing_bracket(c3, c2, c1, c0):
    lo, hi = -3.0, 3.0
    f_lo, f_hi = cubic(c3, c2, c1, c0, lo), cubic(c3, c2, c1, c0, hi)
    if f_lo != 0 and f_hi != 0 and (f_lo > 0) == (f_hi > 0):
        with pytest.raises(ValueError, match="sign change"):
            cubic_root(c3, c2, c1, c0, lo, hi)
        return
    x = cubic_root(c3, c2, c1, c0, lo, hi)
    assert lo <= x <= hi
    slope = abs(3 * c3 * x * x + 2 * c2 * x + c1) + 1e-6
    assert abs(cubic(c3, c2, c1, c0, x)) <= 1e-11 * (1 + abs(c3) + abs(c2) + abs(c1)) or (
        abs(cubic(c3, c2, c1, c0, x)) / slope < 1e-9
    )


@settings(max_examples=examples(200))
@given(st.floats(-0.01, 0.01), st.floats(-0.1, 0.1), st.floats(0.1, 1.0), st.floats(0.0, 1.0))
def test_increasing_root_agrees_with_bisection(c3, c2, c1, frac):
    tau_f = 5.0
    ends = [0.0, tau_f]
    if c3 != 0.0 and 0.0 < -c2 / (3 * c3) < tau_f:
        ends.append(-c2 / (3 * c3))  # the speed's own extremum lies inside
    if min((3 * c3 * t + 2 * c2) * t + c1 for t in ends) <= 0:
        return  # not increasing on the whole interval
    target = frac * cubic(c3, c2, c1, 0.0, tau_f)
    lo, hi = 0.0, tau_f
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if cubic(c3, c2, c1, -target, mid) < 0 else (lo, mid)
    assert increasing_root(c3, c2, c1, -target, tau_f) == pytest.approx(hi, abs=1e-10)


def test_speed_range_includes_an_interior_vertex():
    traj = Trajectory(0.0, 10.0, 0.01, -0.15, 1.0, 0.0)  # v = 0.03τ² − 0.3τ + 1: min at τ = 5
    lo, hi = traj.speed_range()
    assert lo == pytest.approx(0.25)
    assert hi == pytest.approx(1.0)
    assert math.isclose(min(traj.velocity(t / 10) for t in range(101)), lo, abs_tol=1e-12)
