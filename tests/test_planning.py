"""The planner against an independent dense-sampling checker (ALGORITHM.md §3–§4).

The checker below shares no code with mainframe.safety or mainframe.planning: it samples every
constraint densely with numpy, always including the window end points, and inverts positions
by plain bisection. A plan must pass it; T − 1e-4 must fail it (or the exact set).
"""

from __future__ import annotations

import math
import random
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from helpers import examples
from lab.bench.planner import scenario
from mainframe import planning
from mainframe.baseline_solvers import lab_plan, scipy_plan
from mainframe.feasibility import Limits, SpeedLimit, feasible_set
from mainframe.planning import (
    LateralConstraint,
    MergeConstraint,
    NoPlan,
    Plan,
    PlanRequest,
    RearConstraint,
    plan,
    verify,
)
from mainframe.safety import Safety
from mainframe.trajectory import Trajectory, unconstrained

TESTBED = Limits(vmin=0.15, vmax=0.5, umin=-0.45, umax=0.45)
PAPER = Safety(gamma=0.07, rho=1.0)
TOL = 1e-7  # [m] the checker's tolerance on a returned plan
SAMPLES = 4001

# ---------------------------------------------------------------- the independent checker


def _pos(tr: Trajectory, t: np.ndarray | float) -> np.ndarray | float:
    tau = t - tr.t0
    return ((tr.a * tau + tr.b) * tau + tr.c) * tau + tr.d


def _vel(tr: Trajectory, t: np.ndarray | float) -> np.ndarray | float:
    tau = t - tr.t0
    return (3 * tr.a * tau + 2 * tr.b) * tau + tr.c


def sampled_time_at(tr: Trajectory, s: float) -> float:
    lo, hi = tr.t0, tr.tf
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _pos(tr, mid) < s else (lo, mid)
    return hi


def _grid(lo: float, hi: float, n: int) -> np.ndarray:
    return np.linspace(lo, hi, n)  # both end points included: t_j^n is where violations hide


def sampled_gap(
    fol: Trajectory,
    lead: Trajectory,
    lam: float,
    sf: Safety,
    off: float = 0.0,
    start: float = -math.inf,
    end: float = math.inf,
    n: int = SAMPLES,
) -> float:
    """min of p_lead − off − λ − p_fol − δ_fol over the common window within [start, end]."""
    lo, hi = max(fol.t0, lead.t0, start), min(fol.tf, lead.tf, end)
    if lo > hi:
        return math.inf
    t = _grid(lo, hi, n)
    gap = _pos(lead, t) - off - lam - _pos(fol, t) - sf.gamma - sf.rho * _vel(fol, t)
    return float(np.min(gap))


def sampled_short_of(
    tr: Trajectory, s_n: float, t_other: float, sf: Safety, n: int = SAMPLES
) -> float:
    """min of s_n − p − δ over [t0, min(t_other, tf)]; vacuous if t_other ≤ t0."""
    if t_other <= tr.t0:
        return math.inf
    t = _grid(tr.t0, min(t_other, tr.tf), n)
    return float(np.min(s_n - _pos(tr, t) - sf.gamma - sf.rho * _vel(tr, t)))


def sampled_slack(req: PlanRequest, tr: Trajectory, n: int = SAMPLES) -> float:
    """The smallest safety slack [m] of tr as a plan for req, by dense sampling."""
    sf, worst = req.safety, math.inf
    for c in req.rear:
        end = math.inf if c.until is None else sampled_time_at(c.traj, c.until)
        worst = min(worst, sampled_gap(tr, c.traj, c.length, sf, c.offset, end=end, n=n))
    for c in req.lateral:
        t_in, t_jn = sampled_time_at(tr, c.p_i), sampled_time_at(c.traj, c.p_j)
        after = sampled_short_of(tr, c.p_i, t_jn, sf, n)
        worst = min(worst, max(after, sampled_short_of(c.traj, c.p_j, t_in, sf, n)))
    for c in req.merge:
        t_in, t_jn = sampled_time_at(tr, c.p_i), sampled_time_at(c.traj, c.p_j)
        start = max(sampled_time_at(tr, c.p_i if c.near_i is None else c.near_i),
                    sampled_time_at(c.traj, c.p_j if c.near_j is None else c.near_j))
        after = min(
            sampled_short_of(tr, c.p_i, t_jn, sf, n),
            sampled_gap(tr, c.traj, c.length, sf, c.p_j - c.p_i, start=start, n=n),
        )
        first = min(
            sampled_short_of(c.traj, c.p_j, t_in, sf, n),
            sampled_gap(c.traj, tr, req.length, sf, c.p_i - c.p_j, start=start, n=n),
        )
        worst = min(worst, max(after, first))
    return worst


def limit_breach(req: PlanRequest, tr: Trajectory, n: int = SAMPLES) -> float:
    """How far [m/s or m/s²] tr leaves the speed/acceleration limits (0 if it does not)."""
    t = _grid(tr.t0, tr.tf, n)
    v, u, lim = _vel(tr, t), 6 * tr.a * (t - tr.t0) + 2 * tr.b, req.limits
    excess = [lim.vmin - v, v - lim.vmax, lim.umin - u, u - lim.umax]
    for st_ in req.stretches:  # the stretch's own time window, both its ends included
        lo, hi = max(st_.sa, _pos(tr, tr.t0)), min(st_.sb, _pos(tr, tr.tf))
        if lo <= hi:
            ts = _grid(sampled_time_at(tr, lo), sampled_time_at(tr, hi), n)
            excess.append(_vel(tr, ts) - st_.vmax)
    return max(0.0, *(float(np.max(x)) for x in excess))


def independently_ok(req: PlanRequest, tr: Trajectory, tol: float = TOL) -> bool:
    ends = (abs(_pos(tr, tr.tf) - req.S) <= 1e-9 and _vel(tr, tr.t0) == req.v0
            and _pos(tr, tr.t0) == req.s0)
    return ends and limit_breach(req, tr) <= tol and sampled_slack(req, tr) >= -tol


def candidate(req: PlanRequest, tau_f: float) -> Trajectory:
    """The energy-optimal cubic of req's family with travel time tau_f, from its start s0."""
    tr = unconstrained(req.S - req.s0, req.v0, req.t0, tau_f)
    return Trajectory(tr.t0, tr.tf, tr.a, tr.b, tr.c, req.s0)


def infeasible(req: PlanRequest, tau_f: float) -> bool:
    """T = tau_f is infeasible: outside the exact set, or a violation found by either checker."""
    if tau_f not in feasible_set(req.S - req.s0, req.v0, req.limits):
        return True
    tr = candidate(req, tau_f)
    return not independently_ok(req, tr, tol=0.0) or bool(verify(req, tr))


# ---------------------------------------------------------------- random requests


def _planned(draw: st.DrawFn, limits: Limits, dist: float, t0: float) -> Trajectory:
    """Another vehicle's plan: an energy-optimal cubic with a feasible T."""
    v0 = limits.vmin + draw(st.floats(0.0, 1.0)) * (limits.vmax - limits.vmin)
    lo, hi = feasible_set(dist, v0, limits).intervals[0]
    return unconstrained(dist, v0, t0, lo + draw(st.floats(0.0, 0.6)) * (hi - lo))


def _retimed(tr: Trajectory, s: float, t: float) -> Trajectory:
    dt = t - tr.time_at(s)
    return Trajectory(tr.t0 + dt, tr.tf + dt, tr.a, tr.b, tr.c, tr.d)


@st.composite
def requests(draw: st.DrawFn, max_others: int = 10) -> PlanRequest:
    if draw(st.booleans()):
        limits, sf = TESTBED, PAPER
    else:
        vmin = draw(st.floats(0.05, 0.3))
        vmax = vmin + draw(st.floats(0.05, 1.2))
        umin = -draw(st.sampled_from([0.02, 0.05]) | st.floats(0.02, 2.0))  # small: two intervals
        limits = Limits(vmin, vmax, umin, draw(st.floats(0.1, 2.0)))
        sf = Safety(draw(st.floats(0.0, 0.2)), draw(st.floats(0.0, 1.5)))
    dist = draw(st.floats(1.0, 8.0))
    v0 = limits.vmin + draw(st.floats(0.0, 1.0)) * (limits.vmax - limits.vmin)
    nominal = unconstrained(dist, v0, 0.0, feasible_set(dist, v0, limits).intervals[0][0])
    rear, lateral, merge = [], [], []
    for _ in range(draw(st.integers(0, max_others))):
        kind = draw(st.sampled_from(["rear", "lateral", "lateral", "lateral", "merge"]))
        if kind == "rear":
            leader = _planned(draw, limits, dist, -draw(st.floats(0.3, 6.0)))
            rear.append(RearConstraint(leader, draw(st.floats(0.05, 0.2))))
            continue
        p_i = draw(st.floats(0.1, 1.0 if kind == "lateral" else 0.95)) * dist
        if kind == "lateral":
            dist_j = draw(st.floats(1.0, 8.0))
            p_j = draw(st.floats(0.05, 1.0)) * dist_j
        else:
            dist_j = dist - p_i + draw(st.floats(0.2, 5.0))
            p_j = dist_j - (dist - p_i)
        passage = nominal.time_at(p_i) + draw(st.floats(-3.0, 6.0))
        j = _retimed(_planned(draw, limits, dist_j, 0.0), p_j, passage)
        if kind == "lateral":
            # a car is past the point when its rear is (the coordinator's), or at its front
            lam = draw(st.one_of(st.none(), st.floats(0.0, 0.2)))
            clear = (None, None) if lam is None else (min(p_i + lam, dist),
                                                      min(p_j + lam, dist_j))
            lateral.append(LateralConstraint(j, p_i, p_j, *clear))
        else:
            # a shallow merge: the paths come close up to 0.6 m before the point (or not)
            near = draw(st.one_of(st.none(), st.floats(0.0, 0.6)))
            near_i, near_j = (None, None) if near is None else (
                max(0.0, p_i - near), max(0.0, p_j - near))
            merge.append(MergeConstraint(j, draw(st.floats(0.05, 0.2)), p_i, p_j, near_i,
                                         near_j))
    stretches = []
    for _ in range(draw(st.sampled_from([0, 0, 0, 1, 2]))):  # lower limits on stretches (§8)
        sa = draw(st.floats(0.0, 0.9)) * dist
        sb = sa + draw(st.floats(0.05, 1.0)) * (dist - sa)
        cap = limits.vmin + draw(st.floats(0.0, 1.0)) * (limits.vmax - limits.vmin)
        stretches.append(SpeedLimit(sa, sb, cap))
    return PlanRequest(
        dist, v0, 0.0, limits, sf, rear=tuple(rear), lateral=tuple(lateral), merge=tuple(merge),
        length=draw(st.floats(0.05, 0.2)), stretches=tuple(stretches),
    )  # fmt: skip


@st.composite
def mid_requests(draw: st.DrawFn) -> PlanRequest:
    """A request from inside the zone (ALGORITHM.md §8): i's front already at s0 at t0, the
    points it has passed left out; the others' plans and positions as for an entry."""
    req = draw(requests())
    s0 = draw(st.floats(0.02, 0.7)) * req.S
    rear = tuple(replace(c, traj=_retimed(c.traj, s0, -draw(st.floats(0.3, 4.0))))
                 for c in req.rear)  # the car ahead passed i's start a while ago
    return replace(req, s0=s0, rear=rear, lateral=tuple(c for c in req.lateral if c.p_i > s0),
                   merge=tuple(m for m in req.merge if m.p_i > s0))


FAST = settings(max_examples=examples(300), deadline=None,
                suppress_health_check=[HealthCheck.too_slow])
SLOW = settings(max_examples=examples(40), deadline=None,
                suppress_health_check=[HealthCheck.too_slow])

# ---------------------------------------------------------------- properties


@FAST
@given(requests())
def test_every_plan_satisfies_every_constraint_and_is_minimal(req: PlanRequest):
    _holds_and_is_minimal(req)


@FAST
@given(mid_requests())
def test_plans_from_inside_the_zone_satisfy_every_constraint_and_are_minimal(req: PlanRequest):
    event("s0 past a merge's near point" if any(
        m.near_i is not None and m.near_i < req.s0 for m in req.merge) else "s0")
    _holds_and_is_minimal(req)


def _holds_and_is_minimal(req: PlanRequest) -> None:
    result = plan(req)
    others = len(req.rear) + len(req.lateral) + len(req.merge)
    event(f"{type(result).__name__} {result.binding.split(':')[0]}, {others // 4 * 4}+ others")
    dist = req.S - req.s0
    if 2 * dist / req.v0 < feasible_set(dist, req.v0, req.limits).intervals[-1][1]:
        event("premise fails on part of the set (scan)")
    if isinstance(result, NoPlan):
        assert result.reason and result.binding
        return
    tr = result.trajectory
    assert independently_ok(req, tr), (sampled_slack(req, tr), limit_breach(req, tr))
    assert verify(req, tr) == ""
    assert result.binding
    assert infeasible(req, result.T - 1e-4), "T − 1e-4 s is feasible: not minimal"


@SLOW
@given(requests() | mid_requests())
def test_no_smaller_feasible_travel_time_is_missed(req: PlanRequest):
    """A coarse grid over the whole exact set finds no clearly feasible T below the answer."""
    result = plan(req)
    upto = result.T - 1e-3 if isinstance(result, Plan) else math.inf
    for lo, hi in feasible_set(req.S - req.s0, req.v0, req.limits).intervals:
        hi = min(hi, upto)
        for tau_f in np.linspace(lo + 1e-7, hi, max(2, min(150, int((hi - lo) / 0.02)))):
            if tau_f > hi:
                continue
            tr = candidate(req, float(tau_f))
            if sampled_slack(req, tr, n=201) < 1e-6 or limit_breach(req, tr, n=201) > 0:
                continue
            # clearly feasible by a coarse sampling: confirm densely and exactly
            assert not (sampled_slack(req, tr, 20001) >= 1e-6 and not verify(req, tr)), (
                f"T = {tau_f} is feasible but the planner answered {result}"
            )


@FAST
@given(requests(), st.floats(0.0, 1.0))
def test_compiled_checks_agree_with_the_plain_exact_checks(req: PlanRequest, where: float):
    """The planner's fast compiled constraints decide like mainframe.safety at any T."""
    fs = feasible_set(req.S, req.v0, req.limits)
    lo, hi = fs.intervals[-1]
    tau_f = lo + where * (hi - lo)
    checks = planning._compile(req)

    def fast(t: float) -> bool:
        return not planning._recheck(checks, req.limits, unconstrained(req.S, req.v0, 0.0, t))

    def plain(t: float) -> bool:
        return not verify(req, unconstrained(req.S, req.v0, 0.0, t))

    if plain(tau_f - 1e-7) == plain(tau_f) == plain(tau_f + 1e-7):  # not at a tie
        assert fast(tau_f) == plain(tau_f)


# ---------------------------------------------------------------- examples


def test_free_zone_goes_as_fast_as_the_limits_allow():
    result = plan(PlanRequest(5.3, 0.3, 0.0, TESTBED, PAPER))
    assert isinstance(result, Plan)
    assert result.binding == "vmax"
    assert result.T == pytest.approx(feasible_set(5.3, 0.3, TESTBED).intervals[0][0], abs=1e-8)
    assert result.trajectory.velocity(result.trajectory.tf) <= TESTBED.vmax


def test_a_slow_leader_binds_the_rear_end_constraint():
    leader = unconstrained(5.3, 0.4, -2.5, 16.0)
    req = PlanRequest(5.3, 0.4, 0.0, TESTBED, PAPER, rear=(RearConstraint(leader, 0.1),))
    result = plan(req)
    assert isinstance(result, Plan) and result.binding == "rear:0"
    assert independently_ok(req, result.trajectory)
    assert infeasible(req, result.T - 1e-4)


def _crossing(p_i: float, p_j: float, passage: float) -> LateralConstraint:
    j = _retimed(unconstrained(5.8, 0.4, 0.0, 13.0), p_j, passage)
    return LateralConstraint(j, p_i, p_j)


def test_a_crossing_vehicle_makes_i_wait_case_a():
    req = PlanRequest(5.3, 0.4, 0.0, TESTBED, PAPER, lateral=(_crossing(2.2047, 4.6835, 5.0),))
    result = plan(req)
    assert isinstance(result, Plan) and result.binding == "lateral:0:A"
    tr = result.trajectory
    t_jn = req.lateral[0].traj.time_at(4.6835)
    assert tr.time_at(2.2047) > t_jn  # i passes after j
    assert independently_ok(req, tr) and infeasible(req, result.T - 1e-4)


def test_a_crossing_is_free_once_the_slow_cars_rear_has_passed_it():
    # j crawls over the point at 0.15 m/s (0.1 m of car takes it 0.67 s); the paper's rule
    # frees the point when j's front reaches it, and i, δ_i short of it then, would arrive
    # while j's body is still on it
    p_i, p_j, length = 2.2047, 0.6, 0.1  # j at the point at 4 s, past it at 4.67 s
    crawler = Trajectory(0.0, 40.0 / 3.0, 0.0, 0.0, 0.15, 0.0)  # 2 m at 0.15 m/s
    paper = PlanRequest(5.3, 0.4, 0.0, TESTBED, PAPER,
                        lateral=(LateralConstraint(crawler, p_i, p_j),))
    req = replace(paper, lateral=(LateralConstraint(crawler, p_i, p_j, p_i + length,
                                                    p_j + length),))
    before, after = plan(paper), plan(req)
    assert isinstance(before, Plan) and isinstance(after, Plan)
    assert after.binding == "lateral:0:A" and after.T > before.T
    t_clear = crawler.time_at(p_j + length)
    for result in (before, after):  # is i δ_i short of the point when j's rear is past it?
        tr = result.trajectory
        short = p_i - tr.position(t_clear) - (PAPER.gamma + PAPER.rho * tr.velocity(t_clear))
        assert (short >= -1e-9) == (result is after)
    assert independently_ok(req, after.trajectory) and infeasible(req, after.T - 1e-4)
    with pytest.raises(ValueError, match="clear_j"):
        LateralConstraint(crawler, p_i, p_j, clear_j=p_j - 0.01)


def test_a_late_crossing_vehicle_lets_i_go_first_case_b():
    req = PlanRequest(5.3, 0.4, 0.0, TESTBED, PAPER, lateral=(_crossing(2.2047, 4.6835, 9.0),))
    result = plan(req)
    assert isinstance(result, Plan) and result.binding == "vmax"
    assert result.trajectory.time_at(2.2047) < req.lateral[0].traj.time_at(4.6835)
    assert independently_ok(req, result.trajectory)


def test_merging_after_and_before():
    p_i, p_j = 3.4, 5.4  # node 1 of ALGORITHM.md §7: P3 (i) merges into P2 (j)
    early = _retimed(unconstrained(5.8, 0.4, 0.0, 13.0), p_j, 7.0)
    req = PlanRequest(3.8, 0.3, 0.0, TESTBED, PAPER, merge=(MergeConstraint(early, 0.1, p_i, p_j),))
    after = plan(req)
    assert isinstance(after, Plan) and after.binding.startswith("merge:0:")
    assert after.trajectory.time_at(p_i) > early.time_at(p_j)
    assert independently_ok(req, after.trajectory) and infeasible(req, after.T - 1e-4)
    late = _retimed(unconstrained(5.8, 0.3, 0.0, 18.0), p_j, 16.0)
    req = PlanRequest(3.8, 0.3, 0.0, TESTBED, PAPER, merge=(MergeConstraint(late, 0.1, p_i, p_j),))
    first = plan(req)
    assert isinstance(first, Plan) and first.binding == "vmax"
    assert first.trajectory.time_at(p_i) < late.time_at(p_j)
    assert independently_ok(req, first.trajectory)


def test_a_shallow_merge_keeps_the_follower_back_from_where_the_paths_come_close():
    """The soak's 0.8 mm near-miss at the roundabout's P2/P3 merge: P2's car 1 ahead at
    0.32 m/s, P3's car 5 planned at 0.15 m/s to pass the point after it. At the point that
    holds; 0.5 m before it, where the paths are already within a car's width, the two were
    side by side. Compared from the near points on, the follower must wait."""
    p_i, p_j, near_i, near_j = 3.4, 5.4, 2.888, 4.902  # the roundabout's n3 (zone-local)
    leader = _retimed(unconstrained(5.8, 0.3, 0.0, 17.0), p_j, 8.0)
    point = MergeConstraint(leader, 0.1, p_i, p_j)
    shallow = MergeConstraint(leader, 0.1, p_i, p_j, near_i, near_j)
    at_point = plan(PlanRequest(3.8, 0.3, 0.0, TESTBED, PAPER, merge=(point,)))
    req = PlanRequest(3.8, 0.3, 0.0, TESTBED, PAPER, merge=(shallow,))
    near = plan(req)
    assert isinstance(at_point, Plan) and isinstance(near, Plan)
    assert at_point.binding == "merge:0:A" and near.binding == "merge:0:rear"
    assert near.T > at_point.T + 0.3  # it waits for the leader to clear the close stretch
    assert verify(req, at_point.trajectory) == "merge:0"  # the node-only plan is now refused
    assert independently_ok(req, near.trajectory) and infeasible(req, near.T - 1e-4)
    with pytest.raises(ValueError, match="near_i"):
        MergeConstraint(leader, 0.1, p_i, p_j, p_i + 0.1, near_j)


def test_sampling_without_the_window_end_point_accepts_a_violation():
    """The trap of ALGORITHM.md §3: the exact check rejects a T that samples say is fine."""
    req = PlanRequest(5.3, 0.4, 0.0, TESTBED, PAPER, lateral=(_crossing(2.2047, 4.6835, 5.0),))
    result = plan(req)
    assert isinstance(result, Plan)
    lat, t_jn = req.lateral[0], req.lateral[0].traj.time_at(4.6835)
    for early in (1e-3, 2e-3, 3e-3):
        tr = unconstrained(5.3, 0.4, 0.0, result.T - early)
        samples = np.arange(0.0, t_jn, 0.01)  # the lab's sampling: end point excluded
        sampled = np.min(lat.p_i - _pos(tr, samples) - PAPER.gamma - PAPER.rho * _vel(tr, samples))
        exact = sampled_short_of(tr, lat.p_i, t_jn, PAPER)
        assert exact < 0 and verify(req, tr) == "lateral:0"
        if sampled >= 0:
            return  # sampling accepted a violating plan; the exact check did not
    pytest.fail("no sampled acceptance found (the trap needs a window end between samples)")


def test_two_intervals_and_the_scan_beyond_the_monotone_region():
    """Full scale, v0 > 4 vmin: a conflict rules out [4.33, 7.27]; the answer is T_u2 = 10.73.

    Beyond 2S/v0 = 8.67 s a larger T puts i further *ahead* early on (the premise fails), so
    the conflict is timed to be just met at T = 11 s and hence at every T in [10.73, 11].
    """
    limits, sf = Limits(1.0, 30.0, -5.0, 5.0), Safety(10.0, 0.5)
    p_i = 60.0
    probe = unconstrained(130.0, 30.0, 0.0, 11.0)  # i's plan for T = 11 s
    t_star = next(t / 1000 for t in range(20000) if p_i - probe.position(t / 1000)
                  < sf.gamma + sf.rho * probe.velocity(t / 1000))  # fmt: skip
    # j sits within δ_j of the point from t = 0 (so (B) is impossible) and reaches it at t_star
    j = Trajectory(0.0, 40.0, 0.0, 0.0, 10.0 / t_star, 0.0)
    req = PlanRequest(130.0, 30.0, 0.0, limits, sf, lateral=(LateralConstraint(j, p_i, 10.0),))
    (_, end_1), (start_2, _) = feasible_set(130.0, 30.0, limits).intervals
    assert verify(req, unconstrained(130.0, 30.0, 0.0, end_1)) == "lateral:0"
    result = plan(req)
    assert isinstance(result, Plan)
    assert result.T == pytest.approx(start_2, abs=1e-6)
    assert result.binding == "umin"
    assert independently_ok(req, result.trajectory)


def test_premise_failure_is_handled_by_the_scan():
    limits = Limits(vmin=0.1, vmax=1.0, umin=-1.0, umax=1.0)  # v0 = 0.9 > 4 vmin
    crawler = Trajectory(0.0, 40.0, 0.0, 0.0, 0.005, 0.0)  # within δ of its point from t = 0
    lat = LateralConstraint(crawler, 5.5, 0.05)  # ... which it reaches at t = 10 s
    req = PlanRequest(6.0, 0.9, 0.0, limits, PAPER, lateral=(lat,))
    result = plan(req)
    assert isinstance(result, Plan) and result.binding.startswith("lateral:0")
    assert result.T > 2 * 6.0 / 0.9  # beyond the monotone region
    assert independently_ok(req, result.trajectory) and infeasible(req, result.T - 1e-4)


def test_no_plan_names_the_binding_constraint():
    too_close = unconstrained(5.3, 0.4, -0.5, 12.0)  # 0.2 m ahead at entry, needs 0.57 m
    req = PlanRequest(5.3, 0.4, 0.0, TESTBED, PAPER, rear=(RearConstraint(too_close, 0.1),))
    result = plan(req)
    assert isinstance(result, NoPlan)
    assert result.binding == "rear:0" and "rear:0" in result.reason


def test_a_speed_limit_is_met_by_the_sign_and_kept_on_the_stretch():
    """A 0.25 m/s limit on the zone's last 0.3 m (the speed_reduction map): the minimal T
    has the car exactly at the limit where the stretch starts, slower after it (v is
    monotone), and no faster plan keeps it."""
    lim = SpeedLimit(3.0, 3.3, 0.25)
    req = PlanRequest(3.3, 0.5, 0.0, TESTBED, PAPER, stretches=(lim,))
    result = plan(req)
    assert isinstance(result, Plan) and result.binding == "limit:0"
    tr = result.trajectory
    assert tr.velocity(tr.time_at(3.0)) == pytest.approx(0.25, abs=1e-6)
    assert tr.velocity(tr.tf) < 0.25
    assert verify(req, candidate(req, result.T - 1e-4)) == "limit:0"
    # already on the stretch above its limit: no plan, named
    inside = plan(replace(req, s0=3.1, v0=0.3))
    assert isinstance(inside, NoPlan) and inside.binding == "limit:0"


def test_entry_speed_outside_the_limits_has_no_plan():
    result = plan(PlanRequest(5.3, 0.6, 0.0, TESTBED, PAPER))
    assert isinstance(result, NoPlan) and result.binding == "vmax"


def test_malformed_constraints_are_rejected():
    j = unconstrained(5.8, 0.4, 0.0, 13.0)
    with pytest.raises(ValueError, match="outside"):
        LateralConstraint(j, 2.0, 6.0)  # j never reaches s = 6 m
    with pytest.raises(ValueError, match="beyond S"):
        PlanRequest(5.3, 0.4, 0.0, TESTBED, PAPER, lateral=(LateralConstraint(j, 6.0, 4.0),))
    with pytest.raises(ValueError, match="speed is not positive"):
        RearConstraint(Trajectory(0.0, 10.0, 0.0, -0.05, 0.3, 0.0), 0.1)
    with pytest.raises(ValueError, match="finite"):
        PlanRequest(float("inf"), 0.4, 0.0, TESTBED, PAPER)


def test_benchmark_scenarios_and_peers():
    """`minicity bench planner`'s requests and its two peers, on a request with one answer."""
    req = scenario(random.Random(3), 10)
    assert len(req.rear) + len(req.lateral) + len(req.merge) == 10
    req = PlanRequest(5.3, 0.4, 0.0, TESTBED, PAPER, lateral=(_crossing(2.2047, 4.6835, 5.0),))
    ours = plan(req)
    assert isinstance(ours, Plan)
    assert scipy_plan(req) == pytest.approx(ours.T, abs=1e-6)
    lab = lab_plan(req)
    assert lab is not None and ours.T - 0.01 <= lab <= ours.T + 0.05
