"""`car_model: lab`: the servo's dead band and play, the car's trim and wheel radius from its
calibration sheet, the pack that sags and drains, the run's Wi-Fi and camera; and the control
stack that copes with all of it in a whole run (sim)."""

from __future__ import annotations

import argparse
import math
import random

import pytest

from lab import car_models
from lab.cli import main
from lab.runner import experiment
from mainframe.mapfile import load_map
from mainframe.scenario import load_scenario
from minicity.errors import InputError
from schemas.header import Header
from schemas.vehicle import MocapPose, SpeedRef
from vehicle_agent.body import Body, BodyParams
from vehicle_agent.car import LAB_CAR
from vehicle_agent.car_model import Calibration, car_parts, load_calibration
from vehicle_agent.drive_model import DriveModel
from vehicle_agent.emulator_cli import car_models as emulator_models
from vehicle_agent.motor import Motor, MotorParams, MotorState
from vehicle_agent.onboard import AgentCore
from vehicle_agent.servo import Servo, ServoParams

DT = 0.005
HEAD = ("map: roundabout\nlimits: {vmin: 0.15, vmax: 0.5, umin: -0.45, umax: 0.45}\n"
        "safety: {gamma: 0.07, rho: 1.0}\n")


def step_servo(s: Servo, seconds: float, t: float) -> float:
    for _ in range(round(seconds / DT)):
        t += DT
        s.command(s.target, True, t)
        s.step(DT, t)
    return t


def test_the_servo_ignores_what_is_inside_its_dead_band_and_stops_at_its_edge():
    band = math.radians(1.0)
    s = Servo(ServoParams(dead_band=band))
    s.command(0.4 * band, True, 0.0)  # inside half the band: no move
    step_servo(s, 0.2, 0.0)
    assert s.angle == 0.0
    s.command(0.2, True, 0.2)
    step_servo(s, 0.5, 0.2)
    assert s.angle == pytest.approx(0.2 - band / 2)  # stopped once within the band


def test_the_wheels_follow_the_horn_only_once_the_play_is_taken_up():
    play = math.radians(1.0)
    s = Servo(ServoParams(backlash=play))
    s.command(0.1, True, 0.0)
    t = step_servo(s, 0.3, 0.0)
    assert s.wheel_angle == pytest.approx(0.1 - play / 2)
    s.command(0.1 - 0.8 * play, True, t)  # back by less than the play: the wheels stay
    step_servo(s, 0.3, t)
    assert s.wheel_angle == pytest.approx(0.1 - play / 2)


def test_a_trimmed_car_turns_with_its_servo_centred():
    quiet = dict(speed_noise=0.0, yaw_noise=0.0)
    left = Body(BodyParams(steer_trim=math.radians(1.0), **quiet))
    straight = Body(BodyParams(**quiet))
    for _ in range(400):
        left.step(DT, 0.4, 0.0)
        straight.step(DT, 0.4, 0.0)
    assert straight.y == 0.0 and left.y > 0.005


def test_the_pack_drains_sags_under_load_and_bounds_the_speed():
    p = MotorParams(capacity_mah=50.0, internal_ohm=0.03, cell_empty_v=3.5)
    full, low = Motor(p, MotorState(charge=1.0)), Motor(p, MotorState(charge=0.05))
    assert full.open_circuit_v == pytest.approx(8.4) and low.open_circuit_v < 7.1
    for m in (full, low):
        m.command("rpm", LAB_CAR.erpm(1.5), 0.0)  # faster than any duty reaches
        t = 0.0
        for _ in range(200):
            t += DT
            m.command("rpm", LAB_CAR.erpm(1.5), t)
            m.step(DT, t)
    assert full.state.charge < 1.0  # it drained
    assert low.state.v < full.state.v < 1.5  # a low pack reaches less
    ideal = Motor()  # a source that never drains: the old motor, unbounded by a duty limit
    ideal.command("rpm", LAB_CAR.erpm(0.5), 0.0)
    ideal.step(DT, DT)
    assert ideal.state.charge == 1.0 and ideal.voltage <= 7.4


def test_a_lab_car_is_built_from_its_sheet():
    sheet = load_calibration("7")
    parts = car_parts("lab", MotorParams(), BodyParams(), sheet, random.Random(1))
    assert parts.motor.car.wheel_radius == pytest.approx(sheet.wheel_radius_mm / 1000)
    assert parts.body.steer_trim == pytest.approx(math.radians(sheet.steer_trim_deg))
    assert parts.servo.dead_band > 0 and parts.servo.backlash > 0
    assert 0.3 <= parts.charge <= 1.0 and parts.motor.capacity_mah > 0
    ideal = car_parts("ideal", MotorParams(), BodyParams(), None, random.Random(1))
    assert ideal.motor == MotorParams() and ideal.servo == ServoParams()


def test_every_car_of_the_lab_has_a_sheet_and_they_differ():
    sheets = [load_calibration(str(i)) for i in range(1, 51)]
    radii = {s.wheel_radius_mm for s in sheets}
    assert len(radii) > 40 and all(14.0 < r < 18.0 for r in radii)
    assert all(abs(s.steer_trim_deg) <= 2.0 for s in sheets)


def test_a_missing_or_bad_sheet_is_one_line_naming_it(tmp_path):
    with pytest.raises(InputError, match="car99.yaml"):
        load_calibration("99", tmp_path)
    (tmp_path / "car3.yaml").write_text("wheel_radius_mm: -2\nsteer_trim_deg: 0\n")
    with pytest.raises(InputError) as err:
        load_calibration("3", tmp_path)
    assert err.value.field == "wheel_radius_mm"
    assert Calibration(16.0, 0.5).steer_trim_deg == 0.5


def test_the_emulator_takes_one_model_or_one_per_car():
    def models(value: str, cars: list[str]) -> list[str]:
        return emulator_models(argparse.Namespace(car_model=value), cars)
    assert models("lab", ["1", "2"]) == ["lab", "lab"]
    assert models("lab,ideal", ["1", "2"]) == ["lab", "ideal"]
    with pytest.raises(InputError, match="one of ideal, lab"):
        models("real", ["1"])
    with pytest.raises(InputError, match="one value or as many"):
        models("lab,ideal", ["1", "2", "3"])


def test_lab_cars_hear_over_wifi_and_the_cameras_turn_lab_like(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text(HEAD + "car_model: ideal\nvehicles:\n"
                    "  - {id: '1', path: P2}\n  - {id: '4', path: P3, car_model: lab}\n")
    scenario = load_scenario(str(path))
    assert car_models.lab_cars(scenario) == ["4"] and car_models.label(scenario) == "mixed"
    rules = car_models.link_rules(scenario)
    assert {r.nodes for r in rules} == {"agent/4", "mainframe/*"}
    assert {r.key for r in rules} == {"vehicle/4/reference", "mocap/car4", "scene/*",
                                      "vehicle/4/status"}
    assert all(r.delay_ms > 0 and r.jitter_ms > 0 for r in rules)
    assert car_models.camera(scenario)["dropouts"]["rate"] > 0
    path.write_text(HEAD + "vehicles:\n  - {id: '1', path: P2}\n")
    ideal = load_scenario(str(path))
    assert car_models.link_rules(ideal) == [] and car_models.camera(ideal) == {}


def test_a_physical_car_takes_no_model_and_a_bad_model_is_one_line(tmp_path, capsys):
    path = tmp_path / "s.yaml"
    path.write_text(HEAD + "mocap: {system: vicon}\nvehicles:\n  - {id: '1', path: P2, "
                    "physical: true, can_interface: socketcan, can_channel: can0, "
                    "car_model: lab}\n")
    assert main(["run", str(path), "--out", str(tmp_path / "o"), "--mode", "sim"]) == 2
    assert "vehicles[0].car_model" in capsys.readouterr().err
    path.write_text(HEAD + "car_model: real\nvehicles:\n  - {id: '1', path: P2}\n")
    assert main(["run", str(path), "--out", str(tmp_path / "o"), "--mode", "sim"]) == 2
    err = capsys.readouterr().err
    assert "car_model" in err and "Traceback" not in err


def test_a_lab_run_completes_without_a_stop_or_collision_and_on_time(tmp_path):
    """The whole stack against lab cars: every imperfection at once, on the virtual clock."""
    res = experiment(load_scenario("roundabout", "lab"), [1], tmp_path, "sim", plots=False)
    s = res["summary"]
    assert res["car_model"] == "lab"
    assert s["completed"] == 9 and s["collisions"] == 0 and s["stops"] == 0, s
    assert s["exit_time_rmse_pct"] <= 1.0, s


def test_the_agent_measures_its_drives_lag_and_scale():
    """A slow drive (τ 0.46 s) followed at 50 Hz: the fit finds its lag; 10 % longer wheels
    show as a scale of 1.1."""
    model = DriveModel()
    motor = Motor(MotorParams(tau_s=0.46))
    t_ns, v_cmd = 0, 0.0
    for k in range(600):
        v_cmd = 0.4 if (k // 100) % 2 == 0 else 0.15  # steps up and down every 2 s
        motor.command("rpm", LAB_CAR.erpm(v_cmd), t_ns / 1e9)
        model.on_command(t_ns, v_cmd)
        for _ in range(4):
            t_ns += 5_000_000
            motor.step(0.005, t_ns / 1e9)
        model.on_status(t_ns, motor.state.v)
        model.on_travel(motor.state.v * 0.02, 1.1 * motor.state.v * 0.02)
    assert model.tau == pytest.approx(0.46, rel=0.15)
    assert model.scale == pytest.approx(1.1, rel=0.01)
    assert DriveModel().tau is None and DriveModel().scale == 1.0


@pytest.mark.parametrize("tau", [0.06, 0.46])
@pytest.mark.parametrize("offset_ms", [5, 10, 15])
def test_the_lag_fit_holds_when_the_set_point_moves_every_step(tau: float,
                                                               offset_ms: int) -> None:
    """A new set-point every 20 ms, statuses between them: each sample is fitted against the
    set-points in force over its interval (against the latest one, τ 0.06 s came out 1 s)."""
    rng = random.Random(1)
    model, motor = DriveModel(), Motor(MotorParams(tau_s=tau))
    for ms in range(30_000):
        t_ns = ms * 1_000_000
        if ms % 20 == 0:
            v_cmd = 0.3 + 0.1 * rng.uniform(-1.0, 1.0)
            motor.command("rpm", LAB_CAR.erpm(v_cmd), t_ns / 1e9)
            model.on_command(t_ns, v_cmd)
        motor.step(0.001, t_ns / 1e9)
        if ms % 20 == offset_ms:
            model.on_status(t_ns, motor.state.v)
    assert model.tau == pytest.approx(tau, rel=0.15)


def test_braking_is_no_sample_of_the_lag() -> None:
    model, motor = DriveModel(), Motor(MotorParams(tau_s=0.2))
    for k in range(200):
        t_ns = k * 20_000_000
        model.on_command(t_ns, None)
        motor.step(0.02, t_ns / 1e9)
        model.on_status(t_ns + 10_000_000, 0.3 - 0.001 * k)
    assert model.tau is None


def test_an_agent_whose_wheels_roll_further_than_nominal_learns_it_and_commands_less():
    """The mocap sees the car cover 10 % more path than its wheels report: the agent's
    speed estimate and its set-points come out right for a car it was never told about."""
    road = load_map("roundabout")
    path = road.paths["P1"]
    core = AgentCore(road, "7")
    t0, h = 1_800_000_000 * 10**9, Header("test/0", 0, 0)
    core.on_reference(SpeedRef(h, t0, t0 + 10 * 10**9, "P1", 0.4))
    s, wheel = 0.5, 0.4 / 1.1  # the wheels report 0.364 m/s at a true 0.4
    for k in range(400):  # 8 s: 5 windows of the scale's
        t = t0 + k * 20_000_000
        pose = path.pose(path.wrap(s))
        core.on_pose(MocapPose(h, "car7", k, t, pose.x, pose.y, 0.0, 0.0, 0.0,
                               math.sin(pose.heading / 2), math.cos(pose.heading / 2)))
        core.on_status(LAB_CAR.erpm(wheel), t)
        cmd = core.step(t)
        s += 0.4 * 0.02
    assert core.drive.scale == pytest.approx(1.1, rel=0.02)
    assert core.speed == pytest.approx(0.4, rel=0.02)
    assert LAB_CAR.speed(cmd.value) == pytest.approx(0.4 / 1.1, rel=0.02)
    t += 20_000_000  # the mocap jumps 0.3 m (a restart, a mismatched body): not a scale
    pose = path.pose(path.wrap(s + 0.3))
    core.on_pose(MocapPose(h, "car7", 400, t, pose.x, pose.y, 0.0, 0.0, 0.0,
                           math.sin(pose.heading / 2), math.cos(pose.heading / 2)))
    core.on_status(LAB_CAR.erpm(wheel), t)
    scale, seen = core.drive.scale, core.drive._seen_m
    core.step(t)
    assert core.drive._seen_m == seen and core.drive.scale == scale
