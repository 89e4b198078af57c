"""The car's pure cores: motor controller, servo, body physics, tracking controllers."""

from __future__ import annotations

import math
import random

import pytest

from mainframe.roadmap import Path, Segment
from schemas import canframes as cf
from schemas.header import Header
from schemas.vehicle import TrajectoryRef
from vehicle_agent import tracking
from vehicle_agent.body import Body, BodyParams
from vehicle_agent.car import LAB_CAR
from vehicle_agent.hardware import HardwareParams, VirtualCar
from vehicle_agent.motor import Motor, MotorParams
from vehicle_agent.servo import Servo

DT = 0.005


def run_motor(m: Motor, seconds: float, t0: float = 0.0) -> float:
    t = t0
    for _ in range(int(seconds / DT)):
        t += DT
        m.step(DT, t)
    return t


def test_erpm_and_speed_convert_both_ways():
    assert LAB_CAR.speed(LAB_CAR.erpm(0.37)) == pytest.approx(0.37)
    # 0.5 m/s on a 16 mm wheel, 10:1, 2 pole pairs
    assert LAB_CAR.erpm(0.5) == pytest.approx(0.5 / (2 * math.pi * 0.016) * 60 * 10 * 2)


def test_rpm_mode_follows_with_first_order_lag_and_current_limit():
    m = Motor()
    m.command("rpm", LAB_CAR.erpm(0.5), 0.0)
    run_motor(m, 0.1)
    assert 0.05 < m.state.v < 0.5  # accelerating, limited
    run_motor(m, 0.8, 0.1)  # still within the 1 s command timeout
    assert m.state.v == pytest.approx(0.5, abs=1e-3)
    assert m.erpm == pytest.approx(LAB_CAR.erpm(0.5), rel=1e-3)


def test_erpm_limit_holds():
    m = Motor(MotorParams(erpm_limit=5000))
    m.command("rpm", 50_000, 0.0)
    run_motor(m, 0.9)
    assert m.erpm <= 5000 + 1e-6


def test_command_timeout_brakes_as_configured_and_release_coasts():
    braking = Motor()
    braking.command("rpm", LAB_CAR.erpm(0.5), 0.0)
    t = run_motor(braking, 0.99)
    v_before = braking.state.v
    run_motor(braking, 1.0, t)  # no new command: past the 1 s timeout
    assert braking.timed_out and braking.mode == "brake" and braking.state.v == 0.0
    coasting = Motor(MotorParams(timeout_brake_current=0.0))
    coasting.command("rpm", LAB_CAR.erpm(0.5), 0.0)
    t = run_motor(coasting, 0.99)
    run_motor(coasting, 0.3, t)
    assert coasting.mode == "released" and 0 < coasting.state.v < v_before


def test_brake_current_stops_without_reversing():
    m = Motor()
    m.state.v = 0.5
    m.command("brake", 10.0, 0.0)
    run_motor(m, 0.6)
    assert m.state.v == 0.0


def test_servo_rate_limit_range_and_failsafe():
    s = Servo()
    s.command(1.0, True, 0.0)  # beyond range
    assert s.target == pytest.approx(s.params.max_angle)
    s.step(0.01, 0.01)
    assert s.angle == pytest.approx(s.params.rate * 0.01)
    t = 0.01
    for _ in range(8):  # keep commanding for 80 ms: no fail-safe
        t += 0.01
        s.command(0.3, True, t)
        s.step(0.01, t)
    assert not s.failsafe
    for _ in range(15):  # 150 ms of silence
        t += 0.01
        s.step(0.01, t)
    assert s.failsafe and s.angle == 0.0 and not s.enabled


def test_body_without_noise_drives_the_kinematic_circle():
    b = Body(BodyParams(understeer=0.0, speed_noise=0.0, yaw_noise=0.0, steer_lag_s=1e-6,
                        slip=0.0))
    delta = 0.2
    radius = LAB_CAR.wheelbase / math.tan(delta)
    for _ in range(4000):
        b.step(DT, 0.3, delta)
    # centre of the circle is at (0, R) from a start at the origin heading +x
    assert math.hypot(b.x, b.y - radius) == pytest.approx(radius, rel=1e-4)


def test_body_noise_is_seeded_and_grows_with_speed():
    def spread(v: float, seed: int) -> float:
        b = Body(rng=random.Random(seed))
        for _ in range(2000):
            b.step(DT, v, 0.0)
        return abs(b.y)
    assert spread(0.4, 1) == spread(0.4, 1)
    assert spread(0.0, 1) == 0.0
    assert spread(0.5, 2) > 0.0


def test_virtual_car_answers_ping_and_obeys_its_id_only():
    car = VirtualCar(HardwareParams(vesc_id=7))
    replies = car.receive(cf.vesc_frame("VESC_PING", 7, SenderId=1), 0.0)
    assert cf.decode(replies[0]) == cf.Frame("VESC_PONG", 7, {"ControllerId": 7.0, "HwType": 0.0})
    car.receive(cf.vesc_frame("VESC_SET_RPM", 8, ERPM=5000), 0.0)  # another controller's
    assert car.motor.mode == "released"
    car.receive(cf.vesc_frame("VESC_SET_RPM", cf.VESC_BROADCAST, ERPM=5000), 0.0)
    assert car.motor.mode == "rpm"
    names = {cf.decode(f).name for f in car.due_frames(0.0)}
    assert names == {"VESC_STATUS", "VESC_STATUS_4", "VESC_STATUS_5", "SERVO_STATUS"}
    assert car.due_frames(0.001) == []  # not due again yet


def test_virtual_car_acts_on_a_command_from_its_arrival_not_from_the_last_tick():
    """The emulator integrates up to each frame's arrival before applying it: a command that
    arrives 19 ms into a 20 ms truth period moves the car for 1 ms of that period, not 20."""
    def moved(arrival: float) -> float:
        car = VirtualCar(body=Body(BodyParams(speed_noise=0.0, yaw_noise=0.0)))
        car.advance(0.0, 0.005)
        car.advance(arrival, 0.005)
        car.receive(cf.vesc_frame("VESC_SET_RPM", 1, ERPM=20000), arrival)
        car.advance(0.020, 0.005)
        return car.body.x
    assert moved(0.019) < moved(0.010) < moved(0.001)
    car = VirtualCar()
    assert car.advance(1.0, 0.005) == [] and car.t == 1.0  # the first call sets the clock
    frames = car.advance(1.0201, 0.005)  # 5 equal steps of at most 5 ms; status at 50 Hz
    assert car.t == 1.0201 and len(frames) == 4
    assert car.advance(1.0, 0.005) == [] and car.t == 1.0201  # time never runs backwards


def test_trajectory_setpoint_matches_the_cubic_and_extrapolates():
    h = Header("t", 0, 0)
    ref = TrajectoryRef(h, 0, 10**12, "P", 1.0, 10**9, 11 * 10**9, -0.001, 0.02, 0.3, 0.0)
    s, v, u = tracking.trajectory_setpoint(ref, 6 * 10**9)  # τ = 5 s
    assert s == pytest.approx(1.0 + -0.001 * 125 + 0.02 * 25 + 0.3 * 5)
    assert v == pytest.approx(3 * -0.001 * 25 + 2 * 0.02 * 5 + 0.3)
    assert u == pytest.approx(6 * -0.001 * 5 + 0.04)
    s_end, v_end, _ = tracking.trajectory_setpoint(ref, 11 * 10**9)
    s_later, v_later, u_later = tracking.trajectory_setpoint(ref, 12 * 10**9)
    assert s_later == pytest.approx(s_end + v_end) and v_later == v_end and u_later == 0.0


def test_lateral_controller_steers_back_onto_a_line():
    path = Path("L", (Segment("a", 0.0, 0.0, 0.0, 20.0),))
    b = Body(BodyParams(speed_noise=0.0, yaw_noise=0.0), y=0.05)  # 5 cm left of the line
    for _ in range(1600):  # 8 s at 0.4 m/s
        proj = path.project(b.x, b.y, b.yaw)
        b.step(DT, 0.4, tracking.steer(path, proj, 0.4))
    assert abs(path.project(b.x, b.y, b.yaw).offset) < 1e-3
