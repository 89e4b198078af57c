"""The zone coordinator: FCFS planning on the roundabout of ALGORITHM.md §7, and forgetting."""

from __future__ import annotations

import itertools
import random

import pytest
from test_planning import sampled_gap, sampled_short_of, sampled_time_at

from mainframe.coordinator import Coordinator, PlanAnswer, PlanQuery, StoredPlan
from mainframe.feasibility import Limits
from mainframe.safety import Safety
from mainframe.zone import Conflict, Zone, ZonePath

LIMITS = Limits(vmin=0.15, vmax=0.5, umin=-0.45, umax=0.45)
SAFETY = Safety(gamma=0.07, rho=1.0)
TOL = 1e-7  # [m]

# ALGORITHM.md §7: zone lengths and the three conflict nodes, typed in for this test only
ROUNDABOUT = Zone(
    "roundabout",
    {
        "P1": ZonePath("P1", entry_s=0.0, length=5.3, merging_zone=(2.0, 5.3)),
        "P2": ZonePath("P2", entry_s=0.0, length=5.8, merging_zone=(3.4, 5.8)),
        "P3": ZonePath("P3", entry_s=0.0, length=3.8, merging_zone=(3.2, 3.8)),
    },
    (
        Conflict("n1", "merge", "P2", 5.4, "P3", 3.4),
        Conflict("n2", "cross", "P1", 2.2047, "P2", 4.6835),
        Conflict("n3", "cross", "P1", 5.0245, "P2", 3.6033),
    ),
)
RELEASES = [("P2", 0.4, (0.0, 3.0, 6.0)), ("P3", 0.3, (4.16, 7.16, 10.16)),
            ("P1", 0.4, (5.955, 8.955, 11.955))]  # fmt: skip


def _queries() -> list[PlanQuery]:
    return [
        PlanQuery(f"{path.lower()}_{k}", path, t0, v0)
        for path, v0, times in RELEASES
        for k, t0 in enumerate(times)
    ]


def _conflict_free(zone: Zone, held: tuple[StoredPlan, ...]) -> None:
    """Every pair of held plans is safe by the independent sampling checker."""
    for first, second in itertools.combinations(held, 2):  # planning order
        if first.path == second.path:  # same lane: the later entry follows
            assert sampled_gap(second.trajectory, first.trajectory, first.length, SAFETY) >= -TOL
        for con in zone.conflicts_of(second.path):
            if con.path_j != first.path:
                continue
            i, j, p_i, p_j = second.trajectory, first.trajectory, con.s_i, con.s_j
            t_in, t_jn = sampled_time_at(i, p_i), sampled_time_at(j, p_j)
            after = sampled_short_of(i, p_i, t_jn, SAFETY)
            before = sampled_short_of(j, p_j, t_in, SAFETY)
            if con.kind == "merge":
                start = max(t_in, t_jn)
                after = min(after, sampled_gap(i, j, first.length, SAFETY, p_j - p_i, start))
                before = min(before, sampled_gap(j, i, second.length, SAFETY, p_i - p_j, start))
            assert max(after, before) >= -TOL, (second.vehicle, first.vehicle, con.node)


def test_the_release_schedule_of_the_paper_is_planned_conflict_free():
    coordinator = Coordinator(ROUNDABOUT, LIMITS, SAFETY)
    answers = coordinator.plan_all(reversed(_queries()))  # input order does not matter
    assert all(a.feasible for a in answers), [a.reason for a in answers if not a.feasible]
    entry_order = [a.vehicle for a in answers]
    assert entry_order == [q.vehicle for q in sorted(_queries(), key=lambda q: q.t0)]
    assert [p.vehicle for p in coordinator.held] == entry_order  # FIFO
    _conflict_free(ROUNDABOUT, coordinator.held)
    # the schedule forces conflicts: the P3 and P1 vehicles are held back by P2's
    by_vehicle = {a.vehicle: a for a in answers}
    assert by_vehicle["p3_0"].binding.startswith("merge:p2_0@n1")
    assert by_vehicle["p1_0"].binding.startswith("lateral:p2_0@n2")
    for answer in answers:
        held = next(p for p in coordinator.held if p.vehicle == answer.vehicle).trajectory
        assert (answer.t0, answer.tf, answer.a, answer.b, answer.c, answer.d) == (
            held.t0, held.tf, held.a, held.b, held.c, held.d,
        )  # fmt: skip


@pytest.mark.parametrize("seed", range(5))
def test_random_arrival_streams_are_planned_conflict_free(seed: int):
    rnd = random.Random(seed)
    coordinator = Coordinator(ROUNDABOUT, LIMITS, SAFETY)
    clock = dict.fromkeys(ROUNDABOUT.paths, 0.0)
    queries = []
    for k in range(15):
        path = rnd.choice(sorted(ROUNDABOUT.paths))
        clock[path] += rnd.uniform(1.5, 5.0)
        queries.append(PlanQuery(f"v{k:02d}", path, clock[path], rnd.uniform(0.25, 0.5)))
    answers = coordinator.plan_all(queries)
    assert sum(a.feasible for a in answers) >= 10
    _conflict_free(ROUNDABOUT, coordinator.held)


def test_exit_forgets_the_vehicle():
    coordinator = Coordinator(ROUNDABOUT, LIMITS, SAFETY)
    coordinator.plan_all(_queries())
    late = PlanQuery("p1_late", "P1", 14.0, 0.4)
    request, names = coordinator.request(late)
    assert "rear:p1_2" in names.values()
    assert len(request.lateral) == 6  # 3 P2 vehicles × 2 crossings
    for vehicle in ("p2_0", "p2_1", "p2_2", "p1_2"):
        coordinator.exit(vehicle)
    coordinator.exit("nobody")  # unknown: ignored
    request, names = coordinator.request(late)
    assert request.lateral == ()
    assert names == {"rear:0": "rear:p1_1"}
    assert "p2_0" not in {p.vehicle for p in coordinator.held}


def test_simultaneous_entries_are_ordered_by_vehicle_id():
    coordinator = Coordinator(ROUNDABOUT, LIMITS, SAFETY)
    queries = [PlanQuery("b", "P1", 1.0, 0.4), PlanQuery("a", "P2", 1.0, 0.4)]
    answers = coordinator.plan_all(queries)
    assert [a.vehicle for a in answers] == ["a", "b"]


def test_queries_that_break_fcfs_are_refused():
    coordinator = Coordinator(ROUNDABOUT, LIMITS, SAFETY)
    coordinator.plan(PlanQuery("x", "P2", 5.0, 0.4))
    with pytest.raises(ValueError, match="FCFS"):
        coordinator.plan(PlanQuery("y", "P2", 4.0, 0.4))
    with pytest.raises(ValueError, match="not in zone"):
        coordinator.plan(PlanQuery("z", "P9", 6.0, 0.4))


def test_a_vehicle_that_holds_a_plan_and_asks_again():
    coordinator = Coordinator(ROUNDABOUT, LIMITS, SAFETY)
    first = coordinator.plan(PlanQuery("x", "P2", 5.0, 0.4))
    # the same query (its answer was lost, or came twice): the same answer, nothing replanned
    assert coordinator.plan(PlanQuery("x", "P2", 5.0, 0.4)) == first
    # nobody planned against it yet: the new plan replaces the old one
    again = coordinator.plan(PlanQuery("x", "P2", 6.0, 0.3))
    assert again.feasible and again.t0 == 6.0 and again.c == pytest.approx(0.3)
    assert [(p.vehicle, p.trajectory.t0) for p in coordinator.held] == [("x", 6.0)]
    # a new query with no plan: refused, and the old plan stays held
    tailgating = coordinator.plan(PlanQuery("x", "P2", 6.0, 5.0))
    assert not tailgating.feasible
    assert [(p.vehicle, p.trajectory.t0) for p in coordinator.held] == [("x", 6.0)]
    # once another vehicle has planned against it, its plan is kept and the new query refused
    assert coordinator.plan(PlanQuery("y", "P2", 9.0, 0.4)).feasible
    held = coordinator.held
    refused = coordinator.plan(PlanQuery("x", "P2", 7.0, 0.4))
    assert not refused.feasible and refused.binding == "held:y" and "y" in refused.reason
    assert coordinator.held == held
    # after its exit it is a new vehicle to the zone
    coordinator.exit("x")
    coordinator.exit("y")
    assert coordinator.plan(PlanQuery("x", "P2", 12.0, 0.4)).feasible


def test_no_plan_is_not_held_and_names_the_vehicle():
    coordinator = Coordinator(ROUNDABOUT, LIMITS, SAFETY)
    coordinator.plan(PlanQuery("first", "P2", 0.0, 0.4))
    answer = coordinator.plan(PlanQuery("tailgater", "P2", 0.3, 0.4))  # 0.12 m behind
    assert isinstance(answer, PlanAnswer) and not answer.feasible
    assert answer.binding == "rear:first" and "rear:first" in answer.reason
    assert [p.vehicle for p in coordinator.held] == ["first"]
    # the refused car is still on the lane: nobody behind it gets a plan until it leaves
    behind = coordinator.plan(PlanQuery("behind", "P2", 4.0, 0.4))
    assert not behind.feasible and behind.binding == "rear:tailgater"
    assert coordinator.plan(PlanQuery("elsewhere", "P1", 2.0, 0.4)).feasible
    coordinator.exit("tailgater")  # "behind" was refused too and is still there
    assert coordinator.plan(PlanQuery("later", "P2", 5.0, 0.4)).binding == "rear:behind"
    for vehicle in ("behind", "later"):
        coordinator.exit(vehicle)
    assert coordinator.plan(PlanQuery("last", "P2", 6.0, 0.4)).feasible


def test_diverging_lanes_constrain_only_up_to_the_split():
    zone = Zone(
        "fork",
        {
            "A": ZonePath("A", 0.0, 5.0, (2.0, 5.0)),
            "B": ZonePath("B", 0.0, 6.0, (2.0, 6.0)),
        },
        (Conflict("d1", "diverge", "A", 2.0, "B", 2.0),),
    )
    coordinator = Coordinator(zone, LIMITS, SAFETY)
    slow = coordinator.plan(PlanQuery("slow", "B", 0.0, 0.3))
    assert slow.feasible
    request, names = coordinator.request(PlanQuery("fast", "A", 2.5, 0.5))
    assert names == {"rear:0": "rear:slow@d1"} and request.rear[0].until == 2.0
    answer = coordinator.plan(PlanQuery("fast", "A", 2.5, 0.5))
    assert answer.feasible and answer.binding == "rear:slow@d1"
    held = {p.vehicle: p for p in coordinator.held}
    lead, follow = held["slow"].trajectory, held["fast"].trajectory
    split = sampled_time_at(lead, 2.0)
    assert sampled_gap(follow, lead, 0.1, SAFETY, end=split) >= -TOL
    # after the split the faster car may close in on the slow one's (other) path position
    assert sampled_gap(follow, lead, 0.1, SAFETY) < 0
