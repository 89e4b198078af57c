"""The exact state/control feasible set of T (ALGORITHM.md §2), incl. the paper's misprints."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from mainframe.feasibility import Limits, feasible_set, limit_violation
from mainframe.trajectory import Trajectory, unconstrained

TESTBED = Limits(vmin=0.15, vmax=0.5, umin=-0.45, umax=0.45)


def test_two_interval_example():
    fs = feasible_set(130.0, 30.0, Limits(vmin=1.0, vmax=30.0, umin=-5.0, umax=5.0))
    assert len(fs.intervals) == 2
    (lo1, hi1), (lo2, hi2) = fs.intervals
    assert (lo1, hi1, lo2, hi2) == pytest.approx((4.333, 7.268, 10.732, 12.188), abs=6e-4)
    assert fs.lower == "vmax"
    assert 6.0 in fs and 9.0 not in fs and 11.0 in fs and 13.0 not in fs


def test_the_printed_min_lower_bound_is_wrong():
    """S=5.3, v0=0.3: min(T_umax, T_vmax) = 5.03 s ends at 1.43 m/s; the bound is 12.23 s."""
    fs = feasible_set(5.3, 0.3, TESTBED)
    assert fs.intervals[0][0] == pytest.approx(12.23, abs=5e-3)
    printed = unconstrained(5.3, 0.3, 0.0, 5.03)
    assert printed.velocity(5.03) == pytest.approx(1.43, abs=0.01)
    assert limit_violation(printed, TESTBED).startswith("vmax")
    assert not limit_violation(unconstrained(5.3, 0.3, 0.0, fs.intervals[0][0] + 1e-9), TESTBED)


def test_upper_bound_is_the_min_of_vmin_and_umin_bounds():
    fs = feasible_set(5.3, 0.4, TESTBED)
    assert fs.intervals == ((pytest.approx(5.3 * 3 / 1.4), pytest.approx(5.3 * 3 / 0.7)),)
    assert not limit_violation(unconstrained(5.3, 0.4, 0.0, fs.intervals[0][1]), TESTBED)


@pytest.mark.parametrize(("v0", "binding"), [(0.1, "vmin"), (0.0, "vmin"), (0.6, "vmax")])
def test_entry_speed_outside_the_limits_has_no_plan(v0: float, binding: str):
    fs = feasible_set(5.3, v0, TESTBED)
    assert fs.intervals == ()
    assert fs.binding == binding
    assert "entry speed" in fs.reason


def test_non_positive_length_has_no_plan():
    fs = feasible_set(0.0, 0.3, TESTBED)
    assert fs.intervals == () and fs.binding == "S"


@pytest.mark.parametrize(
    "kwargs",
    [
        {"vmin": 0.0, "vmax": 0.5, "umin": -0.45, "umax": 0.45},
        {"vmin": 0.6, "vmax": 0.5, "umin": -0.45, "umax": 0.45},
        {"vmin": 0.15, "vmax": 0.5, "umin": 0.1, "umax": 0.45},
        {"vmin": 0.15, "vmax": 0.5, "umin": -0.45, "umax": 0.0},
        {"vmin": 0.15, "vmax": float("nan"), "umin": -0.45, "umax": 0.45},
    ],
)
def test_limits_are_validated(kwargs: dict[str, float]):
    with pytest.raises(ValueError):
        Limits(**kwargs)


@st.composite
def problems(draw: st.DrawFn) -> tuple[float, float, Limits]:
    vmin = draw(st.floats(0.05, 2.0))
    vmax = vmin + draw(st.floats(0.0, 30.0))
    limits = Limits(vmin, vmax, -draw(st.floats(0.01, 6.0)), draw(st.floats(0.01, 6.0)))
    v0 = vmin + draw(st.floats(0.0, 1.0)) * (vmax - vmin)
    return draw(st.floats(0.5, 200.0)), v0, limits


@given(problems(), st.floats(0.05, 60.0))
def test_set_membership_agrees_with_the_limits_of_the_trajectory(problem, tt: float):
    dist, v0, limits = problem
    fs = feasible_set(dist, v0, limits)
    assert fs.intervals, "v0 within [vmin, vmax] always allows the constant-speed plan"
    assert fs.lower in ("umax", "vmax")
    for (_, hi), (lo2, _) in zip(fs.intervals, fs.intervals[1:], strict=False):
        assert hi < lo2
    near_edge = any(min(abs(tt - lo), abs(tt - hi)) < 1e-7 * tt for lo, hi in fs.intervals)
    if near_edge:
        return
    ok = not limit_violation(unconstrained(dist, v0, 0.0, tt), limits)
    assert ok == (tt in fs)


def test_limit_violation_checks_any_cubic_including_its_vertex():
    dipping = Trajectory(0.0, 10.0, 0.01, -0.15, 0.5, 0.0)  # v = 0.03τ² − 0.3τ + 0.5, min −0.25
    assert limit_violation(dipping, TESTBED).startswith("vmin")
    assert limit_violation(Trajectory(0.0, 1.0, 0.0, 0.3, 0.2, 0.0), TESTBED).startswith("vmax")
    assert limit_violation(Trajectory(0.0, 1.0, -0.1, 0.25, 0.2, 0.0), TESTBED).startswith("umax")
    assert limit_violation(Trajectory(0.0, 0.1, 0.0, -0.25, 0.4, 0.0), TESTBED).startswith("umin")
