"""Mixed traffic in the mainframe's world: human cars as occupants, broken plans, yielding."""

from __future__ import annotations

import pytest

from mainframe.cav import NS, CavCore
from mainframe.coordinator import PlanQuery
from mainframe.scenario import load_scenario
from mainframe.world import HOLD_BACK_M, HUMAN_MARGIN_M, World
from vehicle_agent.bodies import body_gap, corners

ZONE = "roundabout"


@pytest.fixture
def world() -> World:
    return World(load_scenario("mixed"), epoch_ns=0)


def _put(cav: CavCore, front: float, v: float, t: float) -> None:
    """Poses of `cav` with its front bumper at zone-local `front` at time t, moving at v."""
    entry = cav.road.zones[ZONE].paths[cav.path_id].entry_s
    for k in range(10, -1, -1):
        s = cav.path.wrap(entry + front - v * k * 0.01 - cav.params.front_offset)
        pose = cav.path.pose(s)
        cav.on_pose(pose.x, pose.y, pose.heading, int((t - k * 0.01) * NS))


def test_the_human_car_is_tracked_not_driven(world: World):
    human = world.cavs["4"]
    assert human.mode == "human" and not world.done()
    _put(human, 1.0, 0.4, 2.0)
    world.track(human)
    (occ,) = world.coordinators[ZONE].occupants
    assert occ.vehicle == "4" and occ.human and occ.s == pytest.approx(1.0, abs=1e-3)
    assert occ.v == pytest.approx(0.4, abs=0.01)
    assert world.progress() == (0, 6)  # 5 CAVs and the human, none through yet
    _put(human, 5.0, 0.4, 12.0)  # the rear is γ past the zone exit (3.8 m): out
    world.track(human)
    assert world.coordinators[ZONE].occupants == ()
    assert human.passes_done == 1 and world.progress() == (1, 6)  # its pass counts


def _unseen_then_near(world: World) -> tuple[CavCore, CavCore]:
    """Car 1 plans its pass while the human is beyond the horizon; then the human shows up
    1 m before the zone at full speed, due at the merge while car 1 is."""
    human, cav = world.cavs["4"], world.cavs["1"]
    _put(human, -3.0, 0.5, 0.0)
    world.track(human)
    assert world.coordinators[ZONE].occupants == ()
    answer, _ = world.plan(ZONE, PlanQuery("1", "P2", 1.0, 0.4))
    assert answer.feasible and not cav.broken
    _put(human, -1.0, 0.5, 0.5)
    world.track(human)
    assert cav.broken
    return human, cav


def test_a_human_that_turns_up_breaks_the_plan_and_the_cav_in_the_zone_yields(world: World):
    human, cav = _unseen_then_near(world)
    cav.mode, cav.zone, cav._entered = "zone", cav.zones()[0], True
    _put(cav, 2.0, 0.4, 6.0)
    ref = cav.step(6 * NS, world.others())
    assert cav.mode == "yield" and not cav.broken and ref is not None and ref.kind == "speed"
    coord = world.coordinators[ZONE]
    assert coord.held == () and {o.vehicle for o in coord.occupants} == {"1", "4"}
    gamma = world.scenario.safety.gamma
    entry = coord.zone.paths["P2"].entry_s
    (merge,) = [c for c in coord.zone.conflicts_of("P2") if c.kind == "merge"]
    assert merge.near_i < merge.s_i - HOLD_BACK_M  # P3 joins at a shallow angle
    assert world.hold(ZONE, cav) == pytest.approx(entry + merge.near_i - gamma, abs=1e-3)

    # The human goes through; once its rear has cleared the merge, car 1 may go on.
    _put(human, 3.4 + 0.1 + gamma + 0.01, 0.4, 9.0)
    world.track(human)
    assert world.hold(ZONE, cav) is None


def test_a_broken_plan_before_the_entry_is_asked_again(world: World):
    _, cav = _unseen_then_near(world)
    cav.mode, cav.zone = "zone", cav.zones()[0]
    _put(cav, -0.2, 0.4, 0.5)  # 0.2 m before the entry
    cav.step(int(0.5 * NS), world.others())
    assert cav.mode in ("zone", "fallback") and not cav.broken
    assert cav.events[-1].kind in ("plan", "no_plan")
    held = {p.vehicle for p in world.coordinators[ZONE].held}
    assert (cav.mode == "zone") == ("1" in held)
    assert world.coordinators[ZONE].violations() == []


def test_a_cav_taken_over_at_its_station_becomes_a_human_car(world: World):
    cav = world.cavs["1"]
    assert world.plan(ZONE, PlanQuery("1", "P2", 1.0, 0.4))[0].feasible
    _put(cav, 0.5, 0.4, 2.0)
    world.take_over(cav)
    coord = world.coordinators[ZONE]
    assert cav.mode == "human" and coord.held == ()
    assert [(o.vehicle, o.human) for o in coord.occupants] == [("1", True)]


def test_cars_held_for_a_shallow_merge_stand_clear_of_each_other(world: World):
    """P3 joins P2 at a shallow angle: held γ + 0.3 m short of the merge point, a car on each
    stood 2–3 mm apart (found in a soak). Each now holds γ short of where its path comes within
    CLEARANCE of the other."""
    zone = world.scenario.road.zones[ZONE]
    (merge,) = [c for c in zone.conflicts_of("P2") if c.kind == "merge"]
    gamma = world.scenario.safety.gamma
    cars = [world.cavs["1"], world.cavs["4"]]
    assert [c.path_id for c in cars] == ["P2", "P3"]

    def standing(fronts: tuple[float, float]) -> float:
        bodies = []
        for car, (pid, front) in zip(cars, zip(("P2", "P3"), fronts, strict=True), strict=True):
            pose = car.path.pose(zone.paths[pid].entry_s + front - car.params.front_offset)
            bodies.append(corners(pose.x, pose.y, pose.heading))
        return body_gap(*bodies)

    old = standing((merge.s_i - gamma - HOLD_BACK_M, merge.s_j - gamma - HOLD_BACK_M))
    new = standing((merge.near_i - gamma, merge.near_j - gamma))
    assert old < 0.02 < 0.05 < new, (old, new)


def test_a_cav_keeps_a_margin_behind_a_human_car(world: World):
    human, cav = world.cavs["4"], world.cavs["5"]  # both on P3, 5 behind the human
    _put(human, 1.0, 0.3, 3.0)
    _put(cav, 0.6, 0.3, 3.0)
    gap, v = world.leader(cav)
    body_gap_now = 1.0 - 0.6 - cav.params.length  # fronts 0.4 m apart, less its length
    assert gap == pytest.approx(body_gap_now - HUMAN_MARGIN_M, abs=0.01) and v == pytest.approx(
        0.3, abs=0.01)


def test_a_yielder_does_not_hold_for_a_human_stuck_behind_a_cav_that_holds_for_it():
    """Seen in a penetration study: CAV 1 on P2 held for the human on P1 at n1, the human
    waited behind CAV 7, and CAV 7 held for CAV 1, which had begun to yield first."""
    world = World(load_scenario("mixed", "two_humans"), epoch_ns=0)
    first, later, human = world.cavs["1"], world.cavs["7"], world.cavs["8"]
    n1 = next(c for c in world.scenario.road.zones[ZONE].conflicts_of("P2") if c.node == "n1")
    for cav, when in ((first, 1 * NS), (later, 2 * NS)):
        cav.mode, cav.zone, cav._entered, cav.yield_since_ns = "yield", cav.zones()[0], True, when
    _put(first, n1.s_i - HOLD_BACK_M - 0.1, 0.0, 5.0)  # standing short of n1 on P2
    _put(later, n1.s_j - HOLD_BACK_M - 0.1, 0.0, 5.0)  # and on P1
    _put(human, n1.s_j - HOLD_BACK_M - 0.3, 0.0, 5.0)  # queued behind CAV 7
    for car in (first, later, human):
        world.occupy(ZONE, car) if car is not human else world.track(human)
    assert world.hold(ZONE, later) is not None  # 7 gives way to 1, which yielded first
    assert world.hold(ZONE, first) is None  # the human cannot come before 7: 1 goes


def test_a_plan_that_waits_for_a_human_is_made_faster_once_the_human_has_gone(world: World):
    human, cav = world.cavs["4"], world.cavs["1"]
    _put(human, 1.0, 0.3, 0.5)  # on P3: its latest at the merge binds car 1
    world.track(human)
    cav.zone = cav.zones()[0]
    old, _ = world.plan(ZONE, cav._query(int(1.0 * NS), 0.4))
    assert old.feasible and old.binding.startswith("reserved:4")
    cav.mode, cav._entered = "zone", True
    cav.plan = cav._adopt(cav.zone, old)
    t = 4.0
    tau = t - old.t0
    _put(cav, ((old.a * tau + old.b) * tau + old.c) * tau, 0.3, t)
    _put(human, 5.5, 0.5, t)  # gone: past the zone sooner than it might have been
    world.track(human)
    assert world.coordinators[ZONE].occupants == ()
    cav.step(int(t * NS), world.others())
    new = cav._answer
    assert new is not None and new is not old and new.tf < old.tf - 1.0
    assert cav._queued is not None and cav._queued.t0_ns > int(t * NS)  # from its plan's state
    (held,) = world.coordinators[ZONE].held
    assert held.trajectory.tf == new.tf
