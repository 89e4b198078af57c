"""Reservations of uncontrolled (human-driven) cars: a plan keeps clear of the window, and it is
the earliest that does, checked by dense sampling apart from the planner's exact checks."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from helpers import examples
from mainframe.feasibility import Limits, feasible_set
from mainframe.planning import NoPlan, PlanRequest, ReservationConstraint, plan, verify
from mainframe.safety import Safety
from mainframe.trajectory import unconstrained

LIMITS = Limits(0.15, 0.5, -0.45, 0.45)
SAFETY = Safety(0.07, 1.0)


def clear_of(traj, res: ReservationConstraint, samples: int = 20_000) -> bool:
    """Sampled: short of the point by δ until t_to, or at the point by t_from."""
    t = np.linspace(traj.t0, min(res.t_to, traj.tf), samples)
    tau = t - traj.t0
    p = ((traj.a * tau + traj.b) * tau + traj.c) * tau + traj.d
    v = (3 * traj.a * tau + 2 * traj.b) * tau + traj.c
    after = res.t_to <= traj.t0 or bool(np.all(res.p_i - p - SAFETY.gamma - SAFETY.rho * v
                                               >= -1e-7))
    grid = np.linspace(traj.t0, traj.tf, samples)
    g = grid - traj.t0
    reach = grid[np.argmax(((traj.a * g + traj.b) * g + traj.c) * g + traj.d >= res.p_i)]
    return after or reach <= res.t_from + 1e-6


@settings(max_examples=examples(150), deadline=None)
@given(
    dist=st.floats(3.0, 6.0),
    v0=st.floats(0.2, 0.5),
    frac=st.floats(0.2, 0.95),
    start=st.floats(-2.0, 14.0),
    width=st.floats(0.0, 6.0),
)
def test_plans_keep_clear_of_a_reservation_and_are_minimal(dist, v0, frac, start, width):
    res = ReservationConstraint(dist * frac, start, start + width)
    req = PlanRequest(dist, v0, 0.0, LIMITS, SAFETY, reserved=(res,))
    result = plan(req)
    if isinstance(result, NoPlan):
        # nothing in the feasible set keeps clear (checked on a fine grid of T)
        for lo, hi in feasible_set(dist, v0, LIMITS).intervals:
            for tf in np.linspace(lo, hi, 400):
                assert not clear_of(unconstrained(dist, v0, 0.0, float(tf)), res, 2000)
        return
    traj = result.trajectory
    assert verify(req, traj) == ""
    assert clear_of(traj, res)
    earlier = traj.tf - 1e-4
    if earlier - traj.t0 >= feasible_set(dist, v0, LIMITS).intervals[0][0]:
        assert not clear_of(unconstrained(dist, v0, 0.0, earlier), res) or (
            result.binding != "reserved:0:A")


def test_a_window_over_the_point_forces_waiting_or_hurrying():
    dist, v0 = 5.3, 0.4
    free = plan(PlanRequest(dist, v0, 0.0, LIMITS, SAFETY))
    t_free = free.trajectory.tf
    res = ReservationConstraint(2.2, 1.0, 4.5)  # the point is taken from 1 s to 4.5 s
    held = plan(PlanRequest(dist, v0, 0.0, LIMITS, SAFETY, reserved=(res,)))
    assert held.trajectory.tf > t_free and held.binding == "reserved:0:A"
    t_in = held.trajectory.time_at(2.2)
    assert t_in > 4.5  # it reached the point only after the window
