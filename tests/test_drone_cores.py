"""The drone's pure cores: the world ↔ NED mapping, the airframe's limits, and the autopilot's
rules — what it refuses, when it disarms on its own, what its failsafes do. Virtual time."""

from __future__ import annotations

import math

import msgspec
import pytest
from hypothesis import given
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mav

from drones import frames
from drones.emulator.autopilot import Autopilot, AutopilotParams
from drones.emulator.dynamics import Drone, DroneParams
from drones.emulator.streams import Streams
from drones.modes import Mode
from schemas import codec
from schemas.aerial import (
    CommandResult,
    DroneStatus,
    Follow,
    GoTo,
    Hold,
    Land,
    LandOnCar,
    Return,
    TakeOff,
)
from schemas.header import Header
from schemas.keys import DRONE_COMMAND, DRONE_RESULT, DRONE_STATUS

NS = 1_000_000_000
T0 = 1_800_000_000 * NS
ACCEPTED, DENIED, FAILED = mav.MAV_RESULT_ACCEPTED, mav.MAV_RESULT_DENIED, mav.MAV_RESULT_FAILED
angles = st.floats(-10.0, 10.0, allow_nan=False)


# --- frames -----------------------------------------------------------------------------
def test_world_is_enu_and_the_autopilot_frame_is_ned():
    assert frames.world_to_ned(1.0, 2.0, 3.0) == (2.0, 1.0, -3.0)  # north = y, east = x
    assert frames.ned_to_world(2.0, 1.0, -3.0) == (1.0, 2.0, 3.0)
    for world, ned in ((0.0, math.pi / 2), (math.pi / 2, 0.0), (math.pi, -math.pi / 2),
                       (-math.pi / 2, math.pi)):
        assert frames.yaw_world_to_ned(world) == pytest.approx(ned)  # facing east = 90° NED
        assert abs(frames.wrap(frames.yaw_ned_to_world(ned) - world)) < 1e-12
    # roll keeps its sign (right side down in both), pitch flips (FLU: + nose down)
    att = frames.attitude_world_to_ned(frames.Euler(0.1, 0.2, 0.0))
    assert att == pytest.approx((0.1, -0.2, math.pi / 2))


@given(angles, angles, angles)
def test_mappings_invert(x, y, yaw):
    assert frames.ned_to_world(*frames.world_to_ned(x, y, 0.5)) == pytest.approx((x, y, 0.5))
    back = frames.yaw_ned_to_world(frames.yaw_world_to_ned(yaw))
    assert abs(frames.wrap(back - yaw)) < 1e-9
    roll, pitch = math.remainder(x, 1.5), math.remainder(y, 1.5)  # away from gimbal lock
    q = frames.euler_to_quaternion(frames.Euler(roll, pitch, yaw))
    e = frames.quaternion_to_euler(*q)
    assert (e.roll, e.pitch) == pytest.approx((roll, pitch), abs=1e-9)
    assert abs(frames.wrap(e.yaw - yaw)) < 1e-9


def test_a_drone_accelerating_east_pitches_nose_down_in_both_frames():
    d = Drone(DroneParams(gust_accel=0.0), z=1.0, yaw=0.0)  # facing east (+x)
    d.step(0.01, 1.0, 0.0, 0.0, None, True)
    assert d.ax > 0 and d.pitch > 0  # FLU: nose down
    ned = frames.attitude_world_to_ned(frames.Euler(d.roll, d.pitch, d.yaw))
    assert ned.pitch < 0 and ned.yaw == pytest.approx(math.pi / 2)  # FRD: nose down, east


# --- the airframe -----------------------------------------------------------------------
def test_speed_and_acceleration_limits_and_lag():
    p = DroneParams(gust_accel=0.0)
    d = Drone(p, z=1.0)
    dt = 0.01
    prev = 0.0
    for _ in range(300):
        d.step(dt, 10.0, 10.0, 10.0, None, True)
        h = math.hypot(d.vx, d.vy)
        assert h <= p.max_speed_xy + 1e-9 and d.vz <= p.max_climb + 1e-9
        assert (h - prev) / dt <= p.max_accel_xy + 1e-6
        prev = h
    d = Drone(p, z=1.0)
    d.step(dt, 0.1, 0.0, 0.0, None, True)  # small command: first-order lag, not a jump
    assert d.vx == pytest.approx(0.1 * dt / p.velocity_tau_s)


def test_the_floor_holds_and_a_body_on_it_does_not_slide():
    d = Drone(DroneParams(gust_accel=0.0))
    for _ in range(100):
        d.step(0.01, 1.0, 1.0, -1.0, None, True)  # pushing down and sideways on the floor
    assert (d.x, d.y, d.z) == (0.0, 0.0, 0.0) and d.on_ground and d.roll == d.pitch == 0.0
    for _ in range(50):
        d.step(0.01, 0.0, 0.0, 0.5, None, True)
    assert d.z > 0.05 and not d.on_ground


def test_without_thrust_it_falls_and_lands_hard():
    d = Drone(DroneParams(gust_accel=0.0), z=1.0)
    for _ in range(100):
        d.step(0.01, 0.0, 0.0, 0.0, None, False)
    assert d.z == 0.0 and d.hard_landings == 1


def test_the_battery_drains_faster_in_flight_and_sags_under_load():
    ground, air = Drone(DroneParams(gust_accel=0.0)), Drone(DroneParams(gust_accel=0.0), z=1.0)
    for _ in range(1000):
        ground.step(0.01, 0.0, 0.0, 0.0, None, False)
        air.step(0.01, 0.0, 0.0, 0.0, None, True)
    assert 1.0 > ground.charge > air.charge
    idle_v = ground.voltage()
    assert air.current_a > 5.0 and air.voltage() < idle_v
    assert 8.0 < idle_v <= 8.4  # a full 2S pack


def test_tilt_follows_acceleration():
    d = Drone(DroneParams(gust_accel=0.0), z=1.0, yaw=0.0)
    d.step(0.01, 0.0, 1.0, 0.0, None, True)  # accelerate north = to the left of an east heading
    assert d.roll < 0 and abs(d.pitch) < 1e-9  # FLU: left side down
    assert abs(d.roll) == pytest.approx(math.atan2(d.ay, 9.81), rel=1e-6)


# --- the autopilot ----------------------------------------------------------------------
class Clock:
    def __init__(self, ap: Autopilot) -> None:
        self.ap = ap
        self.now = T0

    def run(self, seconds: float, dt: float = 0.01, vision: bool = True,
            gcs: bool = True) -> None:
        for _ in range(round(seconds / dt)):
            self.now += round(dt * NS)
            if vision:
                t = self.ap.truth_ned()
                self.ap.on_vision(t.x, t.y, t.z, self.ap.attitude_ned().yaw, self.now, self.now)
            if gcs:
                self.ap.on_heartbeat(255, mav.MAV_TYPE_GCS, self.now)
            self.ap.step(dt, self.now)

    def cmd(self, command: int, *params: float) -> tuple[int, str]:
        return self.ap.command(command, params, self.now)


def autopilot(**kw: float | str) -> tuple[Autopilot, Clock]:
    ap = Autopilot(AutopilotParams(**kw), Drone(DroneParams(gust_accel=0.0)), 3)  # type: ignore[arg-type]
    return ap, Clock(ap)


def fly(c: Clock, height: float = 1.0) -> None:
    c.run(0.1)
    assert c.cmd(mav.MAV_CMD_DO_SET_MODE, 1, Mode.GUIDED)[0] == ACCEPTED
    assert c.cmd(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)[0] == ACCEPTED
    assert c.cmd(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, height)[0] == ACCEPTED
    c.run(5.0)
    assert c.ap.drone.z == pytest.approx(height, abs=0.02) and not c.ap.taking_off


def test_refuses_what_ardupilot_refuses():
    ap, c = autopilot()
    takeoff = (mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 1.0)
    assert c.cmd(*takeoff) == (FAILED, "Takeoff: not armed")
    assert c.cmd(mav.MAV_CMD_DO_SET_MODE, 1, Mode.GUIDED)[0] == FAILED  # no position yet
    assert "requires position" in c.cmd(mav.MAV_CMD_DO_SET_MODE, 1, Mode.GUIDED)[1]
    assert c.cmd(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) == (ACCEPTED, "")  # STABILIZE needs none
    assert c.cmd(*takeoff) == (FAILED, "Takeoff: not in GUIDED (STABILIZE)")
    assert c.cmd(mav.MAV_CMD_COMPONENT_ARM_DISARM, 0)[0] == ACCEPTED
    c.run(0.1)  # vision arrives
    assert c.cmd(mav.MAV_CMD_DO_SET_MODE, 1, Mode.LAND)[0] == ACCEPTED
    assert c.cmd(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) == (FAILED, "Arm: Mode not armable")
    assert c.cmd(mav.MAV_CMD_DO_SET_MODE, 1, 5) == (FAILED, "Mode change to LOITER failed: "
                                                             "not emulated")
    assert c.cmd(mav.MAV_CMD_DO_SET_MODE, 1, 99)[0] == DENIED
    assert c.cmd(mav.MAV_CMD_DO_SET_MODE, 0, Mode.GUIDED)[0] == DENIED  # no custom-mode flag
    assert c.cmd(mav.MAV_CMD_DO_SET_MODE, 1, Mode.GUIDED)[0] == ACCEPTED
    assert c.cmd(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)[0] == ACCEPTED
    for bad in (0.0, -1.0, math.nan, 50.0):  # at or below the floor, NaN, above the fence
        assert c.cmd(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, bad)[0] == DENIED
    assert c.cmd(*takeoff)[0] == ACCEPTED
    c.run(1.0)
    assert c.cmd(*takeoff) == (FAILED, "Takeoff: already flying")
    assert c.cmd(mav.MAV_CMD_COMPONENT_ARM_DISARM, 0) == (FAILED, "Disarm: not landed")
    assert c.cmd(mav.MAV_CMD_DO_SET_MODE, 1, Mode.STABILIZE)[0] == FAILED
    assert c.cmd(mav.MAV_CMD_DO_REPOSITION)[0] == mav.MAV_RESULT_UNSUPPORTED
    assert ap.armed and ap.mode == Mode.GUIDED


def test_arming_needs_a_consistent_vision_estimate_and_battery():
    ap, c = autopilot()
    assert not ap.on_vision(1.0, 0.0, 0.0, 0.0, c.now, c.now)  # 1 m from the body: rejected
    assert ap.counters["vision_rejected"] == 1 and not ap.position_ok(c.now)
    assert not ap.on_vision(0.0, 0.0, 0.0, 0.0, c.now - NS, c.now)  # a second old
    assert not ap.on_vision(math.nan, 0.0, 0.0, 0.0, c.now, c.now)
    assert ap.on_vision(0.0, 0.0, 0.0, math.pi / 2, c.now, c.now)  # NED yaw of an east heading
    assert ap.position_ok(c.now)
    c.run(1.0, vision=False)
    assert not ap.position_ok(c.now)
    weak = Autopilot(AutopilotParams(position_source="internal"),
                     Drone(DroneParams(gust_accel=0.0), charge=0.2), 3)
    weak.set_mode(Mode.GUIDED, T0)
    assert weak.arm(T0) == (FAILED, "PreArm: Battery below minimum arming capacity")
    assert weak.arm(T0, force=True)[0] == ACCEPTED


def test_disarms_by_itself_on_the_ground_and_after_landing():
    ap, c = autopilot(disarm_delay_s=2.0)
    c.run(0.1)
    c.cmd(mav.MAV_CMD_DO_SET_MODE, 1, Mode.GUIDED)
    c.cmd(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    c.run(1.5)
    assert ap.armed
    c.run(1.0)
    assert not ap.armed  # DISARM_DELAY with no takeoff
    fly(c, 0.5)
    assert c.cmd(mav.MAV_CMD_NAV_LAND) == (ACCEPTED, "")
    assert ap.landed_state() == mav.MAV_LANDED_STATE_LANDING
    c.run(0.5 / 0.3 + 0.5)
    assert ap.drone.z == 0.0 and ap.armed  # touched down; the land detector takes 1 s
    c.run(1.0)
    assert not ap.armed and ap.landed_state() == mav.MAV_LANDED_STATE_ON_GROUND


def test_position_targets_only_in_guided_flight():
    ap, c = autopilot()
    c.run(0.1)
    c.cmd(mav.MAV_CMD_DO_SET_MODE, 1, Mode.GUIDED)
    c.cmd(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    target = (mav.MAV_FRAME_LOCAL_NED, 3576, (1.0, 2.0, -1.0), (0.0, 0.0, 0.0), 0.0)
    assert ap.position_target(*target, c.now) == "not_flying"  # takeoff first
    fly(c)
    assert ap.position_target(mav.MAV_FRAME_BODY_NED, *target[1:], c.now) == "frame"
    assert ap.position_target(target[0], 3576, (math.nan, 0.0, -1.0), *target[3:],
                              c.now) == "invalid"
    assert ap.position_target(target[0], 3576, (0.0, 0.0, -9.0), *target[3:], c.now) == "fence"
    assert ap.position_target(target[0], 0xFFFF, *target[2:], c.now) == "mask"
    assert ap.position_target(*target, c.now) == ""
    c.run(5.0)
    assert (ap.drone.x, ap.drone.y, ap.drone.z) == pytest.approx((2.0, 1.0, 1.0), abs=0.01)
    c.cmd(mav.MAV_CMD_DO_SET_MODE, 1, Mode.LAND)
    assert ap.position_target(*target, c.now) == "not_guided"


def test_gcs_link_loss_lands_in_flight_and_disarms_on_the_ground():
    ap, c = autopilot(link_timeout_s=1.0)
    fly(c)
    c.run(0.9, gcs=False)
    assert ap.mode == Mode.GUIDED
    c.run(0.2, gcs=False)
    assert ap.mode == Mode.LAND and "gcs" in ap.failsafe
    assert ap.system_status() == mav.MAV_STATE_CRITICAL
    c.run(1.0 / 0.3 + 2.0, gcs=False)
    assert ap.drone.z == 0.0 and not ap.armed and ap.drone.hard_landings == 0
    c.run(0.1)  # the GCS is back: failsafe cleared, the mode stays LAND
    assert "gcs" not in ap.failsafe and ap.mode == Mode.LAND
    ap2, c2 = autopilot(link_timeout_s=1.0)
    c2.run(0.1)
    c2.cmd(mav.MAV_CMD_DO_SET_MODE, 1, Mode.GUIDED)
    c2.cmd(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    c2.run(1.5, gcs=False)
    assert not ap2.armed  # armed on the ground when the link went: disarmed


def test_link_loss_with_rtl_returns_home_and_lands():
    ap, c = autopilot(link_timeout_s=1.0, link_action="rtl", rtl_alt=1.2)
    fly(c, 0.8)
    ap.position_target(mav.MAV_FRAME_LOCAL_NED, 3576, (1.0, 1.0, -0.8), (0, 0, 0), 0, c.now)
    c.run(4.0)
    c.run(1.5, gcs=False)
    assert ap.mode == Mode.RTL
    c.run(3.0, gcs=False)
    assert ap.drone.z == pytest.approx(1.2, abs=0.05)  # climbed to RTL_ALT on the way
    c.run(8.0, gcs=False)
    assert not ap.armed and math.hypot(ap.drone.x, ap.drone.y) < 0.05


def test_losing_vision_in_flight_lands():
    ap, c = autopilot()
    fly(c)
    c.run(1.6, vision=False)  # 0.5 s until the estimate is gone, then 1 s of EKF failsafe
    assert ap.mode == Mode.LAND and "ekf" in ap.failsafe
    c.run(6.0, vision=False)
    assert not ap.armed and ap.drone.z == 0.0


def test_low_battery_returns_home():
    ap = Autopilot(AutopilotParams(position_source="internal", battery_arm_pct=15),
                   Drone(DroneParams(gust_accel=0.0), charge=0.225), 3)
    c = Clock(ap)
    fly(c, 0.5)
    assert ap.mode == Mode.GUIDED
    c.run(20.0)
    assert "battery_low" in ap.failsafe and ap.mode == Mode.RTL
    assert any("Battery low" in text for _, text in ap.texts)


def test_message_intervals():
    s = Streams()
    assert s.set_interval(mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 20_000, T0) == ACCEPTED
    assert s.set_interval(mav.MAVLINK_MSG_ID_ATTITUDE, -1, T0) == ACCEPTED
    assert s.set_interval(mav.MAVLINK_MSG_ID_GPS_RAW_INT, 20_000, T0) == FAILED
    counts: dict[int, int] = {}
    for k in range(1000):  # one second at 1 kHz
        for msg_id in s.due(T0 + k * 1_000_000):
            counts[msg_id] = counts.get(msg_id, 0) + 1
    assert counts[mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED] == 50
    assert mav.MAVLINK_MSG_ID_ATTITUDE not in counts
    assert counts[mav.MAVLINK_MSG_ID_HEARTBEAT] == 1
    assert s.set_interval(mav.MAVLINK_MSG_ID_ATTITUDE, 0, T0) == ACCEPTED  # back to default
    assert s.request(mav.MAVLINK_MSG_ID_HOME_POSITION) == ACCEPTED
    assert mav.MAVLINK_MSG_ID_HOME_POSITION in s.due(T0 + 2 * NS)


# --- messages ---------------------------------------------------------------------------
H = Header("mainframe/0", 1, T0)


def test_aerial_messages_round_trip_and_bad_ones_are_rejected():
    commands = [TakeOff(H, "c1", 1.0), GoTo(H, "c2", 1.0, -0.5, 1.2, yaw=0.3),
                Follow(H, "c3", "car2", dx=-0.3), Land(H, "c4", 0.5, 0.5), Land(H, "c5"),
                LandOnCar(H, "c6", "car2", 1.2, 0.4, T0 + 5 * NS), Return(H, "c7"), Hold(H, "c8")]
    for cmd in commands:  # one tagged union on one key
        assert codec.decode(codec.encode(cmd), DRONE_COMMAND.type) == cmd
    result = CommandResult(H, "3", "c6", "land_on_car", "completed", error_m=0.04, wait_s=2.1,
                           flight_s=8.0)
    assert codec.decode(codec.encode(result), DRONE_RESULT.type) == result
    status = DroneStatus(H, "3", True, 12.5, "GUIDED", True, "in_air", 1.0, 2.0, 1.0, 0.1)
    assert codec.decode(codec.encode(status), DRONE_STATUS.type) == status
    for bad in (b'{"type": "goto", "header": {"source": "a", "seq": 0, "stamp_ns": 0}, '
                b'"id": "x", "x": 1e999, "y": 0, "z": 1}',  # infinite
                b'{"type": "takeoff", "header": {"source": "a", "seq": 0, "stamp_ns": 0}, '
                b'"id": "a/b"}',  # not a key chunk
                b'{"type": "takeoff", "header": {"source": "a", "seq": 0, "stamp_ns": 0}, '
                b'"id": "x", "height": -1}',  # below the floor
                b'{"type": "fly_to_the_moon"}', b"[]", b"\x00"):
        with pytest.raises((msgspec.DecodeError, msgspec.ValidationError)):
            codec.decode(bad, DRONE_COMMAND.type)
