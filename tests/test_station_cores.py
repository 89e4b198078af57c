"""The driver station's pure cores: mapping and calibration, the command shaper, the hand-over
and warnings, the scripted human driver (in closed loop with the car-body model), the session
summary and the session file."""

from __future__ import annotations

import math
import random
import time
from dataclasses import replace

import pytest

from driver_station.calibration import Calibration
from driver_station.controls import Controls
from driver_station.human import (
    REACTION_RANGE,
    STEER_DELAY_RANGE,
    HumanDriver,
    HumanParams,
    Seen,
)
from driver_station.mapping import (
    DEFAULT_MAPPING,
    DeadmanInput,
    Mapping,
    PedalAxis,
    Reader,
    SteerAxis,
    load_mapping,
    pedal_value,
    save_mapping,
    steer_value,
)
from driver_station.script import ScriptedSeat
from driver_station.sessionlog import SessionLog, read_session
from driver_station.shaper import Shaper, ShaperParams
from driver_station.station import StationCore
from driver_station.summary import SessionData, summarize
from driver_station.tracks import BodyState, Tracks
from mainframe.mapfile import decode_map, load_map
from minicity.errors import InputError
from schemas import codec
from schemas.header import Header
from schemas.keys import MANUAL, MOCAP, STATUS, Keys
from schemas.vehicle import ManualCommand, MocapPose, VehicleStatus
from vehicle_agent import tracking
from vehicle_agent.bodies import body_gap, corners
from vehicle_agent.body import Body

S = 1_000_000_000
RING = decode_map("""
name: ring
segments:
  circle: {start: [0.8, 0.0, 90], radius: 0.8, angle: 360}
paths:
  C: {segments: [circle], closed: true}
zones:
  north: {paths: {C: {entry: 0.6, length: 1.3}}}
""", "ring")


# --- mapping --------------------------------------------------------------------------
def test_axes_normalise_with_direction_range_and_dead_zone():
    wheel = SteerAxis(axis=0, left=1.0, centre=0.1, right=-0.9, dead_zone=0.1)  # inverted
    assert steer_value(wheel, 1.0) == pytest.approx(1.0)  # full left lock
    assert steer_value(wheel, -0.9) == pytest.approx(-1.0)
    assert steer_value(wheel, 0.15) == 0.0  # inside the dead zone
    assert steer_value(wheel, 0.55) == pytest.approx((0.5 - 0.1) / 0.9)
    assert steer_value(SteerAxis(axis=0, invert=True), -0.5) == pytest.approx(
        steer_value(SteerAxis(axis=0), 0.5))
    pedal = PedalAxis(axis=1, rest=1.0, full=-1.0, dead_zone=0.05)  # a G29-style pedal
    assert pedal_value(pedal, 1.0) == 0.0 and pedal_value(pedal, -1.0) == pytest.approx(1.0)
    assert pedal_value(pedal, 0.0) == pytest.approx((0.5 - 0.05) / 0.95)
    assert pedal_value(pedal, 0.95) == 0.0  # within the dead zone at rest


def test_buttons_are_actions_once_per_press():
    r = Reader(DEFAULT_MAPPING)
    axes = [0.0, -1.0]
    first = r.read(axes, [True, True, False, False])
    assert first.deadman and first.actions == ["manual"] and first.throttle == 1.0
    assert r.read(axes, [True, True, False, False]).actions == []  # still held: no new press
    assert r.read(axes, [False, False, False, True]).actions == ["estop"]


@pytest.mark.parametrize("text, field", [
    ("steer: {axis: left}\nthrottle: {axis: 1}\n", "steer.axis"),
    ("steer: {axis: 0}\nthrottle: {axis: 1, rest: 0.5, full: 0.5}\n", "throttle.full"),
    ("steer: {axis: 0, centre: 2.0}\nthrottle: {axis: 1}\n", "steer.centre"),
    ("steer: {axis: 0}\nthrottle: {axis: 1}\nwheel: 3\n", "wheel"),
    ("steer: {axis: 0}\nthrottle: {axis: 1}\ndeadman: {}\n", "deadman"),
    ("steer: {axis: 0}\nthrottle: {axis: 1}\nlimits: {max_speed: -1}\n", "limits.max_speed"),
    ("steer: {axis: 0}\nthrottle: {axis: 1}\nbuttons: {estop: 300}\n", "buttons.estop"),
    ("deadman: {button: 0}\nthrottle: {axis: 1}\n", "steer"),
    ("steer: {axis: 0}\nthrottle: {axis: 1}\n", "deadman"),  # never assumed
    ("steer: [0\n", "line"),
])
def test_a_bad_mapping_names_file_and_field(tmp_path, text, field):
    path = tmp_path / "m.yaml"
    if "deadman" not in text and field != "deadman":
        text += "deadman: {button: 0}\n"
    path.write_text(text)
    with pytest.raises(InputError) as err:
        load_mapping(path)
    assert err.value.source == str(path) and field in str(err.value), str(err.value)


def test_a_saved_mapping_loads_back(tmp_path):
    m = Mapping(steer=SteerAxis(axis=2, left=0.9, centre=0.0, right=-0.9),
                throttle=PedalAxis(axis=1, rest=-1.0, full=1.0),
                deadman=DeadmanInput(pedal=PedalAxis(axis=3, rest=1.0, full=-1.0)), device="G29")
    save_mapping(m, tmp_path / "m.yaml")
    assert load_mapping(tmp_path / "m.yaml") == m


# --- calibration ----------------------------------------------------------------------
def _calibrate(samples: list[tuple[float, list[float], list[bool]]]) -> Calibration:
    cal = Calibration(DEFAULT_MAPPING, rest_s=1.0, step_timeout_s=3.0)
    for t, axes, buttons in samples:
        cal.feed(t, axes, buttons)
    return cal


def _run(t0: float, t1: float, axes: list[float], buttons: tuple[bool, ...] = (False,) * 4,
         noise: float = 0.0, rng: random.Random | None = None):
    rng = rng or random.Random(0)
    t = t0
    out = []
    while t < t1:
        out.append((t, [a + rng.gauss(0, noise) for a in axes], list(buttons)))
        t += 0.02
    return out


def test_calibration_finds_every_axis_its_range_and_the_deadman():
    rest = [0.02, 1.0, 1.0, -1.0]  # wheel slightly off centre, pedals rest at +1, a spare axis
    seq = _run(0.0, 1.2, rest, noise=0.002)
    seq += _run(1.2, 1.8, [-0.95, 1.0, 1.0, -1.0])  # full left first: left is negative here
    seq += _run(1.8, 2.4, [0.9, 1.0, 1.0, -1.0])
    seq += _run(2.4, 3.0, rest)
    seq += _run(3.0, 3.5, [0.02, 1.0, -1.0, -1.0])  # throttle on axis 2
    seq += _run(3.5, 4.0, rest)
    seq += _run(4.0, 4.5, [0.02, -0.98, 1.0, -1.0])  # brake on axis 1
    seq += _run(4.5, 5.0, rest)
    seq += _run(5.0, 5.2, rest, buttons=(False, False, True, False))  # deadman: button 2
    cal = _calibrate(seq)
    assert cal.step == "done", cal.prompt
    m = cal.result()
    assert (m.steer.axis, m.steer.left, m.steer.right) == (0, -0.95, 0.9)
    assert m.steer.centre == pytest.approx(0.02, abs=0.003)
    assert 0.02 <= m.steer.dead_zone < 0.05
    assert (m.throttle.axis, m.throttle.full) == (2, -1.0)
    assert m.throttle.rest == pytest.approx(1.0, abs=0.003)
    assert m.brake is not None and (m.brake.axis, m.brake.full) == (1, -0.98)
    assert m.deadman.button == 2 and m.buttons == DEFAULT_MAPPING.buttons
    assert Reader(m).read([-0.95, 1.0, -1.0, -1.0], [False, False, True, False]).steer == 1.0


def test_calibration_without_a_brake_pedal_times_out_to_none_and_fails_without_steering():
    rest = [0.0, -1.0]
    seq = _run(0.0, 1.2, rest) + _run(1.2, 1.6, [1.0, -1.0]) + _run(1.6, 2.0, [-1.0, -1.0])
    seq += _run(2.0, 2.5, rest) + _run(2.5, 3.0, [0.0, 1.0]) + _run(3.0, 3.5, rest)
    seq += _run(3.5, 10.5, rest)  # no brake, no deadman: both time out
    cal = _calibrate(seq)
    assert cal.step == "done"
    m = cal.result()
    assert m.brake is None and m.deadman == DEFAULT_MAPPING.deadman and m.steer.left == 1.0
    stuck = _calibrate(_run(0.0, 5.0, rest))
    assert stuck.step == "failed" and "steer" in stuck.reason


# --- the command shaper ---------------------------------------------------------------
def test_pedals_accelerate_brake_and_the_deadman_stops_everything():
    sh = Shaper(ShaperParams(accel=0.5, brake=1.0, max_speed=0.4))
    drive = Controls(throttle=1.0, deadman=True)
    for _ in range(50):  # 1 s at 50 Hz
        out = sh.step(drive, 0.02)
    assert out.speed == pytest.approx(0.4) and out.deadman  # capped at max_speed
    for _ in range(10):  # 0.2 s of full brake, and the coasting of a released throttle
        out = sh.step(Controls(brake=1.0, deadman=True), 0.02)
    assert out.speed == pytest.approx(0.4 - (1.0 + sh.params.coast) * 0.2)
    out = sh.step(Controls(throttle=1.0, deadman=False), 0.02)
    assert out.speed == 0.0 and not out.deadman
    assert sh.step(drive, 0.02).speed == pytest.approx(0.01)  # from rest again
    sh2 = Shaper()
    for _ in range(100):
        out = sh2.step(drive, 0.02, measured=0.05)  # the car is held back
    assert out.speed == pytest.approx(0.05 + sh2.params.windup)


def test_steering_is_limited_and_rate_limited_and_reverse_engages_only_at_rest():
    sh = Shaper(ShaperParams(max_steer=0.4, steer_rate=2.0))
    out = sh.step(Controls(steer=1.0, deadman=True), 0.02)
    assert out.steer == pytest.approx(0.04)
    for _ in range(20):
        out = sh.step(Controls(steer=1.0, deadman=True), 0.02)
    assert out.steer == pytest.approx(0.4)
    for _ in range(5):
        sh.step(Controls(throttle=1.0, deadman=True), 0.02)
    moving = sh.step(Controls(throttle=1.0, deadman=True, actions=["reverse"]), 0.02)
    assert moving.speed > 0 and not sh.reverse  # refused while moving
    sh.step(Controls(deadman=False), 0.02)
    sh.step(Controls(deadman=True, actions=["reverse"]), 0.02, measured=0.0)
    assert sh.reverse
    for _ in range(100):
        out = sh.step(Controls(throttle=1.0, deadman=True), 0.02)
    assert out.speed == pytest.approx(-sh.params.max_reverse)
    assert sh.direct(9.0, -2.0, True).speed == sh.params.max_speed
    assert sh.direct(math.nan, math.inf, True).speed == 0.0


# --- hand-over and warnings -----------------------------------------------------------
def _status(mode: str, stamp: int, faults: tuple[str, ...] = ()) -> VehicleStatus:
    return VehicleStatus(Header("agent/7", 0, stamp), "7", mode, "", 0.0, 0.0, 0.0, 0.0,
                         list(faults))


def test_take_over_hand_back_and_refusal():
    from driver_station.shaper import Shaped

    core = StationCore("7", "st1")
    shaped = Shaped(0.3, 0.1, True)
    assert core.step(0, shaped).command is None  # observing: nothing sent
    core.on_action("manual", 1 * S)
    cmd = core.step(1 * S, shaped).command
    assert cmd is not None and cmd.request == "manual" and cmd.speed == 0.3 and cmd.deadman
    core.on_status(_status("idle", 3 * S), 3 * S)
    core.on_pose(3 * S)
    assert any("refuses station st1" in w for w in core.warnings(3 * S))
    core.on_status(_status("manual", 3 * S + 100, ("pose_stale",)), 3 * S)
    assert not any("refuses" in w for w in core.warnings(3 * S))
    assert "car 7: pose_stale" in core.warnings(3 * S)
    core.on_action("auto", 4 * S)
    back = core.step(4 * S, shaped).command
    assert back is not None and back.request == "auto" and not back.deadman
    assert core.step(4 * S + S // 2, shaped).command is not None
    assert core.step(5 * S + S // 10, shaped).command is None and core.intent == "none"
    core.on_action("estop", 6 * S)
    assert core.step(6 * S, shaped).estop is True
    assert core.step(6 * S + 1, shaped).estop is None  # once
    core.on_estop(True, "lab")
    assert core.warnings(6 * S)[0] == "E-STOP engaged (lab)"
    assert "car 7 pose stale (3000 ms)" in core.warnings(6 * S)
    assert core.command_rate(5 * S) == 1.0


# --- the scripted human driver ---------------------------------------------------------
def _drive(road_path, seed: int, seconds: float, leader_speed=None, leader_s: float = 1.0,
           reaction: float | None = None):
    """The human in closed loop with the car-body model (and a leader tracking the path with
    the agent's controller); (lateral errors, body gaps, human speeds)."""
    fixed = {"reaction_s": reaction} if reaction is not None else {}
    hp = HumanParams.draw(seed, **fixed)
    drv = HumanDriver(road_path, hp, seed)
    p0 = road_path.pose(0.0)
    me = Body(x=p0.x, y=p0.y, yaw=p0.heading, rng=random.Random(seed))
    lead = None
    if leader_speed is not None:
        q = road_path.pose(leader_s)
        lead = Body(x=q.x, y=q.y, yaw=q.heading, rng=random.Random(seed + 1))
        lead_hint = leader_s
    wheel = lead_wheel = 0.0
    cmd_v = cmd_steer = 0.0
    dt, t = 0.005, 0.0
    errors, gaps, speeds = [], [], []
    step = 0
    while t < seconds:
        if step % 4 == 0:  # the station's 50 Hz
            others = [Seen("L", lead.x, lead.y, lead.yaw, lead.v)] if lead else []
            d = drv.step(t, Seen("me", me.x, me.y, me.yaw, me.v), others)
            cmd_v, cmd_steer = d.speed, max(-0.4, min(0.4, d.steer))
            if t > 3.0:
                errors.append(road_path.project(me.x, me.y, me.yaw, hint=d.s).offset)
            if lead:
                gaps.append(body_gap(corners(me.x, me.y, me.yaw),
                                     corners(lead.x, lead.y, lead.yaw)))
            speeds.append(me.v)
        wheel += (cmd_v - wheel) * min(1.0, dt / 0.06)  # the motor's speed loop
        me.step(dt, wheel, cmd_steer)
        if lead:
            pr = road_path.project(lead.x, lead.y, lead.yaw, hint=lead_hint)
            lead_hint = pr.s
            lead_wheel += (leader_speed(t) - lead_wheel) * min(1.0, dt / 0.06)
            lead.step(dt, lead_wheel, tracking.steer(road_path, pr, lead.v))
        t += dt
        step += 1
    return errors, gaps, speeds


def test_human_parameters_are_drawn_from_the_seed_in_their_ranges():
    drawn = [HumanParams.draw(s) for s in range(40)]
    assert all(REACTION_RANGE[0] <= p.reaction_s <= REACTION_RANGE[1] for p in drawn)
    assert all(STEER_DELAY_RANGE[0] <= p.steer_delay_s <= STEER_DELAY_RANGE[1] for p in drawn)
    assert len({p.reaction_s for p in drawn}) > 30
    assert HumanParams.draw(5) == HumanParams.draw(5)
    assert HumanParams.draw(5, reaction_s=0.5).reaction_s == 0.5


def test_human_follows_the_roundabout_paths():
    road = load_map("roundabout")
    for seed, pid in ((1, "P1"), (2, "P2"), (3, "P3")):
        errors, _, speeds = _drive(road.paths[pid], seed, 25.0)
        rms = math.sqrt(sum(e * e for e in errors) / len(errors))
        assert rms < 0.025 and max(map(abs, errors)) < 0.07, (pid, rms)
        assert max(speeds) > 0.4  # it gets up to its desired speed (0.5 m/s)


def _stop_and_go(t: float) -> float:
    """A leader that brakes at 1 m/s² to a stop twice (0.25, then 0.35 m/s)."""
    if t < 8:
        return 0.25
    if t < 8.25:
        return 0.25 - (t - 8)
    if t < 14:
        return 0.0
    if t < 20:
        return min(0.35, (t - 14) * 0.45)
    if t < 20.35:
        return 0.35 - (t - 20)
    return 0.0


@pytest.mark.parametrize("seed, reaction", [(1, 1.2), (2, 0.4), (3, None)])
def test_human_keeps_a_gap_behind_a_braking_leader(seed, reaction):
    errors, gaps, speeds = _drive(RING.paths["C"], seed, 26.0, _stop_and_go, 1.0, reaction)
    assert min(gaps) > 0.04, "too close"  # s0 = 0.07 m, less the gap-estimation error
    assert max(speeds) > 0.3  # it did follow, not just stay behind
    assert speeds[-1] < 0.03  # and stopped (or creeps, as people do) behind the leader
    assert 0.04 < gaps[-1] < 0.15
    assert math.sqrt(sum(e * e for e in errors) / len(errors)) < 0.02


def test_the_same_seed_drives_the_same_way():
    a = _drive(RING.paths["C"], 7, 6.0, lambda t: 0.2)
    b = _drive(RING.paths["C"], 7, 6.0, lambda t: 0.2)
    assert a == b


def test_a_car_crossing_the_lane_ahead_is_a_leader_and_one_beside_it_is_not():
    drv = HumanDriver(load_map("roundabout").paths["P3"])  # straight along y = −0.8
    crossing = Seen("x", -2.0, -0.84, math.pi / 2, 0.3)  # across the lane, 1.2 m ahead
    beside = Seen("y", -2.0, -0.62, 0.0, 0.3)  # the next lane over
    behind = Seen("z", -3.6, -0.8, 0.0, 0.3)
    ld = drv.leader(0.0, [crossing, beside, behind])
    assert ld is not None and ld.id == "x" and ld.v == pytest.approx(0.0, abs=1e-9)
    assert ld.gap == pytest.approx(1.4 - 0.0875 - 0.035, abs=0.01)


# --- session summary and file -------------------------------------------------------------
def _pose(t: float, x: float, y: float, yaw: float) -> tuple[int, float, float, float]:
    return (int(t * S), x, y, yaw)


def test_summary_counts_distance_stops_gaps_near_misses_and_zone_time():
    circle = RING.paths["C"]
    own, status = [], []
    t = 0.0
    s = 0.0
    while t < 20.0:  # 0.25 m/s round the ring, a stop between 8 and 10 s
        v = 0.0 if 8.0 <= t < 10.0 else 0.25
        q = circle.pose(s)
        own.append(_pose(t, q.x, q.y, q.heading))
        if round(t * 100) % 10 == 0:
            status.append((int(t * S), v, "manual"))
        s += v * 0.01
        t += 0.01
    q = circle.pose(3.0)
    r = math.hypot(q.x, q.y)
    out_x, out_y = q.x + 0.16 * q.x / r, q.y + 0.16 * q.y / r  # 0.16 m outside the ring
    other = [_pose(k * 0.01, out_x, out_y, q.heading) for k in range(2000)]
    data = SessionData(car="7", meta={"start_ns": "0", "end_ns": str(20 * S)}, own=own,
                       others={"8": other}, status=status)
    summary, series = summarize(data, RING)  # passing a car parked beside the ring at 9 cm
    assert summary["duration_s"] == 20.0
    assert summary["distance_m"] == pytest.approx(0.25 * 18, abs=0.05)
    assert summary["stops"] == 1
    assert summary["min_gap_m"] == pytest.approx(0.16 - 0.035 - 0.035, abs=0.005)
    assert summary["near_misses"] == 0 and summary["collisions"] == 0
    north = summary["zones"]["north"]
    assert north["entries"] == 1 and north["time_s"] == pytest.approx(1.3 / 0.25, abs=0.1)
    assert summary["manual_s"] == pytest.approx(19.9, abs=0.2)
    assert series.gap and series.zones["north"]
    # driven into the parked car: a collision; brushing past at 2 cm: a near miss
    crash = [_pose(k * 0.02, -1.0 + 0.01 * k, 0.0, 0.0) for k in range(100)]
    parked = [_pose(k * 0.02, -0.5, 0.0, 0.0) for k in range(100)]
    brush = [_pose(k * 0.02, -1.0 + 0.01 * k, 0.09, 0.0) for k in range(100)]
    hit, _ = summarize(SessionData("7", own=crash, others={"8": parked}), None)
    near, _ = summarize(SessionData("7", own=brush, others={"8": parked}), None)
    assert hit["collisions"] == 1 and hit["min_gap_m"] == 0.0
    assert near["near_misses"] == 1 and near["collisions"] == 0
    assert near["min_gap_m"] == pytest.approx(0.02, abs=1e-6)


def test_a_session_file_round_trips_and_keeps_garbage_out_of_the_summary(tmp_path):
    keys = Keys("lab")
    path = tmp_path / "s.mcap"
    with SessionLog(path, keys, {"car": "7", "station": "st1", "driver": "ada",
                                 "map": RING.source}) as log:
        now = time.time_ns()
        for k in range(100):
            t = now + k * 10_000_000
            q = RING.paths["C"].pose(k * 0.005)
            yaw = q.heading
            for body, dx in (("car7", 0.0), ("car8", 0.3)):
                m = MocapPose(Header("mocap/mocap", k, t), body, k, t, q.x + dx, q.y, 0.0,
                              0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))
                log.record(keys.key(MOCAP, body=body), codec.encode(m), t)
            if k % 10 == 0:
                st = VehicleStatus(Header("agent/7", k, t), "7", "manual", "C", 0.0, 0.5, 0, 0)
                log.record(keys.key(STATUS, car="7"), codec.encode(st), t)
            cmd = ManualCommand(Header("station/st1", k, t), "7", "st1", 0.5, 0.0, True,
                                "manual")
            log.record(keys.key(MANUAL, car="7"), codec.encode(cmd), t)
        log.record(keys.key(MOCAP, body="car7"), b"\x00garbage", now)
        log.record("lab/not/ours", b"{}", now)
    data = read_session(path)
    assert data.meta["driver"] == "ada" and int(data.meta["end_ns"]) >= int(
        data.meta["start_ns"])
    assert len(data.own) == 100 and len(data.others["8"]) == 100
    assert len(data.status) == 10 and len(data.commands) == 100
    summary, _ = summarize(data, RING)
    assert summary["commands"] == 100 and summary["speed"]["max"] == 0.5
    assert summary["min_gap_m"] is not None
    cut = tmp_path / "cut.mcap"  # as a killed station leaves it: no summary, no footer
    cut.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    partial = read_session(cut)
    assert partial.meta["truncated"] == "true" and partial.meta["driver"] == "ada"
    assert summarize(partial, RING)[0]["truncated"]
    with pytest.raises(ValueError):
        bad = tmp_path / "bad.mcap"
        bad.write_bytes(b"not an mcap file at all")
        read_session(bad)


def test_tracks_estimate_speed_along_the_heading_and_ignore_stale_poses():
    tr = Tracks()
    for k in range(30):
        tr.on_pose("car1", k * 10_000_000, 0.3 * k * 0.01, 0.0, 0.0, k)
    tr.on_pose("car1", 5, 99.0, 99.0, 0.0, 0)  # older than the last: ignored
    b = tr.get("car1")
    assert b is not None and b.x == pytest.approx(0.087) and b.v == pytest.approx(0.3)
    for k in range(30, 60):
        tr.on_pose("car1", k * 10_000_000, 0.087 - 0.2 * (k - 29) * 0.01, 0.0, 0.0, k)
    assert tr.get("car1").v == pytest.approx(-0.2)  # reversing
    assert [b.body for b in tr.fresh(60 * 10_000_000, 50_000_000)] == ["car1"]
    assert tr.fresh(10 * S, 50_000_000) == []


def test_the_scripted_seat_waits_for_its_start_brakes_blind_and_finds_its_path():
    road = load_map("roundabout")
    q = road.paths["P2"].pose(1.0)
    seat = ScriptedSeat(road, HumanParams.draw(1), 1, "car5", start_s=2.0)
    now = 100 * S
    me = BodyState("car5", now, now, q.x, q.y, q.heading, 0.0)
    held = seat.step(now, [me])
    assert not held.deadman and held.speed == 0.0 and seat.path == "P2"  # matched
    seat.epoch_ns = now
    assert not seat.step(now + S, [replace(me, t_ns=now + S)]).deadman  # not yet
    go = seat.step(now + 3 * S, [replace(me, t_ns=now + 3 * S)])
    assert go.deadman and seat.started(now + 3 * S)
    blind = seat.step(now + 4 * S, [replace(me, t_ns=now + 3 * S)])  # its pose is 1 s old
    assert not blind.deadman and blind.speed == 0.0 and seat.decision is None
