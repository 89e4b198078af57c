"""What keeps cars apart when a plan's assumption breaks: the mainframe's guards (a stop point
short of the car ahead, a run-up that turns to following, a plan left when the car ahead is
too near or the car is off it, a failed car handed back) and the car's own emergency brake."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from helpers import examples
from mainframe.cav import NS, PLAN_DEVIATION_M, CavCore
from mainframe.mainframe_cli import Mainframe
from mainframe.mapfile import load_map
from mainframe.roadmap import Path
from mainframe.scenario import load_scenario
from mainframe.world import World
from minicity.clock import VirtualClock
from minicity.config import LinkConfig
from minicity.inprocess import Network
from minicity.link import Link
from schemas.header import Header
from schemas.vehicle import BodyState, MocapPose, MocapScene, SpeedRef, VehicleStatus
from vehicle_agent import aeb
from vehicle_agent.bodies import body_gap, corners
from vehicle_agent.car import LAB_CAR
from vehicle_agent.onboard import AgentCore

ROAD = load_map("roundabout")
T0 = 1_800_000_000 * NS
H = Header("test/0", 0, T0)


def _put(cav: CavCore, s: float, v: float, t: float) -> None:
    """Poses of `cav` with its rear axle at path s at time t, moving at v."""
    for k in range(10, -1, -1):
        p = cav.path.pose(cav.path.wrap(s - v * k * 0.01))
        cav.on_pose(p.x, p.y, p.heading, int((t - k * 0.01) * NS))


@pytest.fixture
def world() -> World:
    return World(load_scenario("roundabout"), epoch_ns=0)


def test_a_stop_before_the_entry_stays_short_of_the_car_waiting_there(world: World):
    lead, me = world.cavs["1"], world.cavs["2"]  # both on P2, 2 behind 1
    zone = me.zones()[0]
    me.zone = lead.zone = zone
    entry_rear = zone.entry - me.params.front_offset
    _put(lead, entry_rear - 0.05, 0.0, 5.0)  # stopped at its own stop point
    _put(me, entry_rear - 0.6, 0.3, 5.0)
    stop = me._stop_before_entry(world.others())
    lead_rear = lead.s - 0.0125
    assert stop.stop_s is not None
    assert me.path.delta(stop.stop_s + me.params.front_offset, lead_rear) >= 0.1 - 1e-6
    lead.s = me.s + 5.0  # the car ahead gone: the stop point is the entry again
    lead.x = lead.y = 99.0
    far = me._stop_before_entry(world.others())
    assert far.stop_s == pytest.approx(me.path.wrap(entry_rear - 0.05), abs=1e-6)


def test_a_run_up_behind_a_stopped_car_turns_to_following_it(world: World):
    lead, me = world.cavs["1"], world.cavs["2"]
    me.zone = lead.zone = me.zones()[0]
    me.mode = "release"
    _put(lead, me.stage_s + 0.35, 0.0, 3.0)
    _put(me, me.stage_s + 0.1, 0.4, 3.0)
    ref = me._approach(3 * NS, world.others())
    assert me.mode == "cruise" and ref is not None and ref.kind == "speed"
    assert ref.accel < 0.0  # braking for it


def test_a_baseline_run_up_closing_on_a_slow_car_gives_way_to_idm():
    """No coordinator orders a baseline's run-ups: one behind a car still moving, but
    slowly, follows it under IDM instead of driving into it (the 50-car city's beltway)."""
    world = World(load_scenario("corridor", "baseline"), epoch_ns=0)
    lead, me = world.cavs["1"], world.cavs["2"]  # both on E, 2 behind 1
    me.zone = lead.zone = me.zones()[0]
    at = me.zone.entry - me.params.front_offset - me.params.baseline_range - 2.0
    for far, mode in ((1.5, "release"), (0.3, "cruise")):
        me.mode = "release"
        _put(me, at, 0.3, 3.0)
        _put(lead, at + far, 0.1, 3.0)
        ref = me._approach(3 * NS, world.others())
        assert me.mode == mode, far
        assert (ref is not None and ref.kind == "speed" and ref.accel < 0.0) == (
            mode == "cruise")


def test_no_plan_is_asked_for_behind_a_car_stopped_at_the_entry(world: World):
    """A plan's run-up to the entry would drive at the car standing there: it follows it."""
    lead, me = world.cavs["1"], world.cavs["2"]
    me.zone = lead.zone = me.zones()[0]
    me.mode, me._v_cmd = "cruise", 0.2
    entry_rear = me.zone.entry - me.params.front_offset
    _put(lead, entry_rear - 0.05, 0.0, 6.0)
    _put(me, entry_rear - 0.3, 0.2, 6.0)  # within plan_ahead_m of the entry, 0.15 m behind
    asked = []
    others = world.others(plan=lambda zone, q: asked.append(q) or world.plan(zone, q))
    ref = me.step(6 * NS, others)
    assert asked == [] and me.mode == "cruise"
    assert ref is not None and ref.kind == "speed" and ref.accel < 0.0


def test_a_car_off_its_plan_leaves_it(world: World):
    me = world.cavs["1"]
    z = me.zones()[0]
    answer, _ = world.plan(z.zone, me._query(int(2 * NS), 0.4))
    assert answer.feasible
    me.mode, me.zone, me._entered = "zone", z, True
    me.plan = me._plan_ref(z, answer)
    t = 5 * NS
    on_plan = me.plan.position(t)
    _put(me, on_plan, 0.4, t / NS)
    assert not me._off_plan()
    old = me.plan
    _put(me, on_plan - PLAN_DEVIATION_M - 0.02, 0.0, t / NS)  # it stopped: behind its plan
    assert me._off_plan()
    ref = me.step(t, world.others())
    # a plan for the rest of the pass from where it stands, after a run-up from rest
    assert me.mode == "zone" and me.plan is not None and me.plan != old
    assert ref is not None and ref.kind == "trajectory" and ref.c == 0.0
    at_start = me.path.wrap(me.plan.position(me.plan.t0_ns))
    assert me.path.wrap(ref.position(me.plan.t0_ns)) == pytest.approx(at_start)
    assert 0.0 < me.path.delta(me.s, at_start) < 0.1


def test_a_failed_car_is_an_obstacle_then_is_handed_back_where_it_stands(world: World):
    me = world.cavs["4"]
    z = me.zones()[0]
    me.mode, me.zone = "zone", z
    _put(me, z.entry + 1.0, 0.0, 8.0)  # 1 m into the zone, stopped
    world.take_over(me, "failed")
    assert me.mode == "failed" and me.failed_ns == me.pose_ns
    (occ,) = world.coordinators[z.zone].occupants
    assert occ.vehicle == "4" and occ.human  # planned around like a human car
    assert not world.done()  # the others still to go
    world.hand_back(me, 11 * NS)
    assert me.mode == "yield" and me.yield_since_ns == me.failed_ns
    assert me.events[-1].kind == "rejoined"
    other = world.cavs["5"]
    other.zone = other.zones()[0]
    _put(other, other.zone.entry - 0.5, 0.0, 11.0)
    world.take_over(other, "failed")
    world.hand_back(other, 12 * NS)
    assert other.mode == "fallback"  # just before its zone: a plan from rest


# --- the car's own emergency brake -----------------------------------------------------------
def _body(name: str, s: float, offset: float = 0.0, age_s: float = 0.0,
          heading_turn: float = 0.0, v: float = 0.3) -> BodyState:
    p = ROAD.paths["P1"].pose(s)
    nx, ny = -math.sin(p.heading), math.cos(p.heading)
    return BodyState(name, T0 - int(age_s * NS), p.x + offset * nx, p.y + offset * ny,
                     p.heading + heading_turn, v)


ME = _body("car7", 1.0)


@pytest.mark.parametrize(("body", "gap", "v_along"), [
    (_body("car9", 1.3), 0.3 - 0.1, 0.3),  # in the lane, rear axles 0.3 m apart: 0.2 m gap
    (_body("car9", 1.25, heading_turn=math.pi / 2), 0.25 - 0.0875 - 0.035, 0.0),  # crossing
    (_body("car9", 1.3, offset=0.2), math.inf, 0.0),  # the next lane
    (_body("car9", 0.9), math.inf, 0.0),  # behind
    (_body("car9", 1.3, age_s=1.0), math.inf, 0.0),  # a stale scene says nothing
    (_body("car7", 1.3), math.inf, 0.0),  # itself
])
def test_the_obstacle_ahead_is_only_a_body_in_the_lane_ahead(body, gap, v_along):
    got, v = aeb.obstacle_ahead(ROAD.paths["P1"], 1.0, ME, [body], T0)
    assert got == pytest.approx(gap, abs=1e-3) and v == pytest.approx(v_along, abs=1e-6)


CITY = load_map("city")


def _brute_obstacle(path: Path, s: float, me: BodyState, bodies: list[BodyState]) -> float:
    """The brake's nearest gap by projecting every body near enough (no stretch test)."""
    p, best = aeb.AebParams(), math.inf
    for b in bodies:
        if b.body == me.body or math.hypot(b.x - me.x, b.y - me.y) > p.look_ahead + LAB_CAR.length:
            continue
        pr = path.project(b.x, b.y, None, hint=s, window=(0.0, p.look_ahead))
        if pr.distance <= p.half_width and path.delta(s, pr.s) > 0.0:
            best = min(best, body_gap(corners(me.x, me.y, me.yaw), corners(b.x, b.y, b.yaw)))
    return best


@given(st.sampled_from(sorted(CITY.paths)), st.floats(0.0, 1.0), st.lists(
    st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0), st.floats(-math.pi, math.pi)),
    min_size=1, max_size=8))
@settings(max_examples=examples(300), deadline=None)
def test_the_lane_ahead_test_finds_what_projecting_every_body_finds(pid, at, offsets):
    """The brake measures the lane ahead once and projects only the bodies in it: the same
    gap as projecting every body, on every route of the city (arcs, loops, open ends)."""
    path = CITY.paths[pid]
    s = at * path.length
    pose = path.pose(s)
    me = BodyState("car1", T0, pose.x, pose.y, pose.heading)
    bodies = [BodyState(f"car{k + 2}", T0, pose.x + dx, pose.y + dy, yaw)
              for k, (dx, dy, yaw) in enumerate(offsets)]
    gap, _ = aeb.obstacle_ahead(path, s, me, bodies, T0)
    assert gap == _brute_obstacle(path, s, me, bodies)


@given(st.sampled_from(sorted(CITY.paths)), st.floats(0.0, 1.0), st.floats(0.0, 0.7),
       st.lists(st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0), st.floats(-math.pi, math.pi),
                          st.floats(0.0, 0.7)), min_size=1, max_size=8))
@settings(max_examples=examples(300), deadline=None)
def test_the_brake_looks_only_as_far_as_its_speed_needs(pid, at, v, offsets):
    """Scanning only for bodies nearer than `reach(v)` decides as the whole look-ahead does,
    and finds the same gap wherever it is below that reach."""
    path = CITY.paths[pid]
    s = at * path.length
    pose = path.pose(s)
    me = BodyState("car1", T0, pose.x, pose.y, pose.heading)
    bodies = [BodyState(f"car{k + 2}", T0, pose.x + dx, pose.y + dy, yaw, v=vb)
              for k, (dx, dy, yaw, vb) in enumerate(offsets)]
    within = aeb.reach(v)
    full = aeb.obstacle_ahead(path, s, me, bodies, T0)
    near = aeb.obstacle_ahead(path, s, me, bodies, T0, within=within)
    assert min(near[0], within) == min(full[0], within)
    assert aeb.must_brake(v, *near) == aeb.must_brake(v, *full)


def test_must_brake_when_the_gap_is_less_than_the_stopping_distance():
    p = aeb.AebParams()
    v = 0.4
    need = v * v / (2 * p.decel) + p.margin
    assert aeb.must_brake(v, need - 0.01) and not aeb.must_brake(v, need + 0.01)
    assert not aeb.must_brake(0.0, p.margin + 0.001) and not aeb.must_brake(v, math.inf)
    assert not aeb.must_brake(v, p.margin + 0.001, v_other=v)  # as fast as we are: no closing


def _driving_agent() -> AgentCore:
    """Car 7's agent on P1 at 0.4 m/s, with a fresh pose, status and speed reference."""
    core = AgentCore(ROAD, "7")
    p = ROAD.paths["P1"].pose(1.0)
    qz, qw = math.sin(p.heading / 2), math.cos(p.heading / 2)
    core.on_status(core.params.car.erpm(0.4), T0)
    core.on_pose(MocapPose(H, "car7", 1, T0, p.x, p.y, 0.0, 0.0, 0.0, qz, qw))
    core.on_reference(SpeedRef(H, T0 - NS, T0 + NS, "P1", 0.4))
    return core


def test_the_agent_brakes_for_a_stopped_car_ahead_whatever_its_reference_says():
    core = _driving_agent()
    assert core.step(T0).kind == "rpm" and core.mode == "auto"  # a free road: it drives
    core.on_scene(MocapScene(H, [_body("car3", 1.25, v=0.0)]))  # stopped 0.15 m ahead
    cmd = core.step(T0 + 10_000_000)
    assert cmd.kind == "brake" and "aeb" in core.faults and core.aeb_brakes == 1
    core.on_scene(MocapScene(H, [_body("car3", 2.5)]))  # it drove on
    assert core.step(T0 + 20_000_000).kind == "rpm"


def test_the_agent_stops_hard_once_the_mainframe_it_saw_is_gone():
    """Its plans are void for every car at once: e-stop braking, not a gentle stop."""
    core = _driving_agent()
    core.on_mainframe(False)  # never seen: nothing to lose yet
    assert core.step(T0).kind == "rpm"
    core.on_mainframe(True)
    core.on_mainframe(False)
    cmd = core.step(T0 + 10_000_000)
    assert (cmd.kind, cmd.value) == ("brake", core.params.estop_current)
    assert "mainframe_lost" in core.faults


def test_the_scene_carries_each_bodys_speed_over_the_last_period():
    from mocap_bridge.observation import Observation
    from mocap_bridge.scene import SceneBuilder

    sb = SceneBuilder()
    sb.add(Observation("car1", 1, T0, 0, 1.0, 2.0, 0.0, 0.0, 0.0, 0.0, 1.0))
    (first,) = sb.message(H).bodies
    assert first.v == 0.0 and (first.x, first.y, first.yaw) == (1.0, 2.0, 0.0)
    sb.add(Observation("car1", 6, T0 + 50_000_000, 0, 1.02, 2.0, 0.0, 0.0, 0.0, 0.0, 1.0))
    (second,) = sb.message(H).bodies
    assert second.v == pytest.approx(0.4)
    (again,) = sb.message(H).bodies  # no new frame of it: as it was
    assert again.v == pytest.approx(0.4)


def test_a_car_blocking_a_yielder_with_priority_takes_its_priority(world: World):
    """Cars 1 and 2 share P2, 2 queued behind 1; 2 began to yield first. Car 1 must not hold
    for a third car that holds for 2 — so 1 yields with 2's priority."""
    lead, back = world.cavs["1"], world.cavs["2"]
    z = lead.zones()[0]
    for cav, s, since in ((lead, z.entry + 1.0, 8.12), (back, z.entry + 0.6, 8.10)):
        cav.mode, cav.zone, cav._entered = "yield", z, True
        cav.yield_since_ns = int(since * NS)
        _put(cav, s, 0.0, 9.0)
    assert world.occupant(lead, z.zone).since == pytest.approx(8.10)
    assert world.occupant(back, z.zone).since == pytest.approx(8.10)
    back.mode = "zone"  # not yielding (on its plan): its place in the order does not count
    assert world.occupant(lead, z.zone).since == pytest.approx(8.12)


def test_priority_passes_along_a_queue_that_shares_an_approach_lane():
    """Intersection: car 2 (S→W) queued behind car 1 (S→N) on the south approach, 2 yielding
    first. Car 1 takes 2's priority and never holds for 2 (which cannot pass it)."""
    world = World(load_scenario("intersection"), epoch_ns=0)
    front, back = world.cavs["1"], world.cavs["2"]
    for cav, s, since in ((front, 6.43, 4.678), (back, 6.26, 4.658)):
        cav.mode, cav.zone, cav._entered = "yield", cav.zones()[0], True
        cav.yield_since_ns = int(since * NS)
        _put(cav, s, 0.0, 30.0)
    assert world.leader_car(back)[1] is front and world._queued_behind("2", front)
    zone = front.zone.zone
    assert world.occupant(front, zone).since == pytest.approx(4.658)
    world.occupy(zone, back)
    world.occupy(zone, front)
    assert world.hold(zone, front) is None  # nobody else there: it goes


def test_a_status_sent_after_its_agent_was_seen_gone_brings_the_car_back():
    """A mainframe that lost its own session (hung past its lease) saw every agent's token go,
    and not every token came back (6 of 9 in a soak): the cars stayed failed, unplanned, for
    the rest of the run. An agent that speaks after it was seen gone is back."""
    clock = VirtualClock(T0)
    transport = Network(clock).open("mainframe/main")
    link = Link(LinkConfig(prefix="minicity"), "mainframe", "main", transport=transport,
                clock=transport.clock)
    mf = Mainframe(load_scenario("roundabout"), link, use_truth=False)
    mf.world = World(mf.scenario, epoch_ns=T0)
    cav = mf.world.cavs["1"]
    cav.mode = "cruise"

    def status(stamp_ns: int) -> VehicleStatus:
        return VehicleStatus(Header("agent/1", 1, stamp_ns), "1", "auto", "P2", 0.0, 0.3, 0.0,
                             0.0)

    clock.run_until(T0 + NS)
    mf._on_alive("agent", "1", False)
    assert cav.agent_gone and cav.gone_ns == T0 + NS
    mf._on_status(status(T0 + NS - 50_000_000))  # sent before it went (a delayed status)
    assert cav.agent_gone and not cav.agent_back
    cav.mode = "failed"  # its shell took it over as an obstacle
    mf._on_status(status(T0 + NS + 100_000_000))
    assert cav.agent_back
    link.close()
