"""Plans from inside the zone (ALGORITHM.md §8): the coordinator plans the rest of a pass from
a CAV's state at t0, against the held plans, ahead of it and behind it."""

from __future__ import annotations

import itertools
import random

import pytest
from test_coordinator import LIMITS, ROUNDABOUT, SAFETY, TOL, _queries
from test_planning import sampled_gap, sampled_short_of, sampled_time_at

from mainframe.coordinator import Coordinator, PlanQuery, StoredPlan
from mainframe.occupancy import Occupant
from mainframe.trajectory import Trajectory
from mainframe.zone import Zone


def _ahead_at(a: Trajectory, b: Trajectory, shift_b: float = 0.0) -> bool:
    """Whether a is ahead of b (b's s less shift_b on a's path) when both plans have begun."""
    t = max(a.t0, b.t0)
    return a.position(t) > b.position(t) - shift_b


def _pair_safe(zone: Zone, x: StoredPlan, y: StoredPlan) -> bool:
    """x and y keep every safety constraint of ALGORITHM.md §3 by dense sampling, whichever
    started its plan inside the zone: points a plan began past are behind it."""
    i, j = x.trajectory, y.trajectory
    if x.path == y.path:
        lead, fol = (x, y) if _ahead_at(i, j) else (y, x)
        return sampled_gap(fol.trajectory, lead.trajectory, lead.length, SAFETY) >= -TOL
    for con in zone.conflicts_of(x.path):
        if con.path_j != y.path:
            continue
        p_i, p_j = con.s_i, con.s_j
        if con.kind == "cross":
            if i.d >= p_i or j.d >= p_j:
                continue
            t_in, t_jn = sampled_time_at(i, p_i), sampled_time_at(j, p_j)
            if max(sampled_short_of(i, p_i, t_jn, SAFETY),
                   sampled_short_of(j, p_j, t_in, SAFETY)) < -TOL:
                return False
        elif con.kind == "merge":
            if i.d >= p_i or j.d >= p_j:  # one was on the shared rest already: lane order
                if _ahead_at(i, j, p_j - p_i):
                    gap = sampled_gap(j, i, x.length, SAFETY, p_i - p_j)
                else:
                    gap = sampled_gap(i, j, y.length, SAFETY, p_j - p_i)
                if gap < -TOL:
                    return False
                continue
            t_in, t_jn = sampled_time_at(i, p_i), sampled_time_at(j, p_j)
            start = max(t_in, t_jn)
            after = min(sampled_short_of(i, p_i, t_jn, SAFETY),
                        sampled_gap(i, j, y.length, SAFETY, p_j - p_i, start))
            before = min(sampled_short_of(j, p_j, t_in, SAFETY),
                         sampled_gap(j, i, x.length, SAFETY, p_i - p_j, start))
            if max(after, before) < -TOL:
                return False
    return True


def _all_safe(coordinator: Coordinator) -> None:
    for x, y in itertools.combinations(coordinator.held, 2):
        assert _pair_safe(coordinator.zone, x, y), (x.vehicle, y.vehicle)


@pytest.mark.parametrize("seed", range(12))
def test_a_cav_that_fell_behind_its_plan_is_planned_again_from_where_it_is(seed: int):
    """The paper's schedule planned; then, at a random moment, a random CAV is found behind
    and slower than its plan. It asks from there: a plan, if any, starts at its state, ends
    at the exit and keeps clear of every held plan, those behind it too."""
    rng = random.Random(seed)
    coordinator = Coordinator(ROUNDABOUT, LIMITS, SAFETY)
    assert all(a.feasible for a in coordinator.plan_all(_queries()))
    planned = 0
    for _ in range(6):
        held = rng.choice(coordinator.held)
        tr = held.trajectory
        t1 = tr.t0 + rng.uniform(0.1, 0.7) * tr.T
        s1 = tr.position(t1) - rng.uniform(0.0, 0.4)
        v1 = max(LIMITS.vmin, tr.velocity(t1) - rng.uniform(0.0, 0.2))
        if s1 <= tr.d:
            continue
        coordinator.exit(held.vehicle)
        answer = coordinator.plan(PlanQuery(held.vehicle, held.path, t1, v1, s0=s1))
        if not answer.feasible:
            assert answer.reason and answer.binding
            continue
        planned += 1
        new = Trajectory(answer.t0, answer.tf, answer.a, answer.b, answer.c, answer.d)
        assert (new.t0, new.d, new.c) == (t1, s1, v1)
        assert new.position(new.tf) == pytest.approx(ROUNDABOUT.paths[held.path].length)
        _all_safe(coordinator)
    assert planned or seed % 3, "no re-plan was feasible in this seed"


def test_a_plan_that_would_close_on_the_car_behind_is_refused():
    coordinator = Coordinator(ROUNDABOUT, LIMITS, SAFETY)
    lead = coordinator.plan(PlanQuery("a", "P2", 0.0, 0.4))
    follow = coordinator.plan(PlanQuery("b", "P2", 2.0, 0.4))
    assert lead.feasible and follow.feasible
    a = coordinator.held[0].trajectory
    coordinator.exit("a")
    t1 = 4.0
    fallen = coordinator.plan(PlanQuery("a", "P2", t1, LIMITS.vmin, s0=a.position(t1) - 0.3))
    assert not fallen.feasible and fallen.binding == "front:b"
    assert [p.vehicle for p in coordinator.held] == ["b"]  # b's plan stands
    on_time = coordinator.plan(PlanQuery("a", "P2", t1, a.velocity(t1), s0=a.position(t1)))
    assert on_time.feasible  # where its old plan had it: b is safe behind it
    _all_safe(coordinator)


def test_points_behind_the_start_constrain_nothing():
    """A P1 car inside the zone past n2 is not held up by the P2 car crossing n2 next."""
    coordinator = Coordinator(ROUNDABOUT, LIMITS, SAFETY)
    p2 = coordinator.plan(PlanQuery("x", "P2", 0.0, 0.4))
    assert p2.feasible
    t_n2 = coordinator.held[0].trajectory.time_at(4.6835)
    mid = coordinator.plan(PlanQuery("y", "P1", t_n2 - 0.5, 0.4, s0=2.5))
    assert mid.feasible and "n2" not in mid.binding
    _all_safe(coordinator)


def test_a_cav_inside_the_zone_plans_around_a_human_at_the_points_ahead_only():
    coordinator = Coordinator(ROUNDABOUT, LIMITS, SAFETY)
    # a human on P2 about to cross n2 (P1 s = 2.2047) and then n3 (P1 s = 5.0245)
    coordinator.occupy(Occupant("h", "P2", 3.0, 0.3, 10.0))
    behind_n2 = coordinator.plan(PlanQuery("c", "P1", 10.0, 0.3, s0=2.6))
    assert behind_n2.feasible
    assert "reserved:h@n3" in behind_n2.binding or behind_n2.binding in ("vmax", "umax")
    assert coordinator.violations() == []
    assert coordinator.occupants[0].vehicle == "h"


def test_a_yielding_cav_that_gets_a_plan_is_no_longer_an_occupant():
    coordinator = Coordinator(ROUNDABOUT, LIMITS, SAFETY)
    coordinator.occupy(Occupant("c", "P1", 1.0, 0.0, 5.0, human=False))
    answer = coordinator.plan(PlanQuery("c", "P1", 5.75, 0.225, s0=1.08))
    assert answer.feasible and answer.d == 1.08
    assert coordinator.occupants == () and [p.vehicle for p in coordinator.held] == ["c"]


def test_a_start_outside_the_zone_is_refused():
    coordinator = Coordinator(ROUNDABOUT, LIMITS, SAFETY)
    with pytest.raises(ValueError, match="s0"):
        coordinator.plan(PlanQuery("c", "P3", 1.0, 0.3, s0=3.8))
