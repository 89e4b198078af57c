"""The onboard agent with its emulated hardware, each car two processes, the test process
standing in for mocap and the mainframe: tracking accuracy, every watchdog, e-stop, manual
mode and hostile input."""

from __future__ import annotations

import math
import os
import time

import can
import pytest
from rig import TRACK, Rig, S

from helpers import wait_until
from mainframe.mapfile import load_map
from minicity.link import Link
from schemas import canframes as cf
from schemas.keys import ESTOP, MANUAL, MOCAP, REFERENCE
from schemas.vehicle import EStop, ManualCommand

pytestmark = pytest.mark.hil  # real processes, Zenoh sessions or sockets

ROAD = load_map(TRACK)


@pytest.fixture
def rig(link_env, tmp_path, monkeypatch):
    monkeypatch.setenv("MINICITY_CAN_DIR", str(tmp_path / "can"))
    link_env.group.env["MINICITY_CAN_DIR"] = str(tmp_path / "can")
    with Link(link_env.config, "test", "rig") as link:
        yield Rig(link_env, link)


def track_errors(car, path_id: str, t0: int, length: float) -> tuple[float, float | None]:
    """Lateral RMS from ground truth after t0, and when the car passed s0 + length."""
    path = ROAD.paths[path_id]
    errs, hint, exit_ns = [], None, None
    for _, t in car.truth:
        pr = path.project(t.x, t.y, t.yaw, hint=hint)
        hint = pr.s
        if t.header.stamp_ns >= t0:
            errs.append(pr.offset)
            if exit_ns is None and pr.s >= length:
                exit_ns = t.header.stamp_ns
    rms = math.sqrt(sum(e * e for e in errs) / len(errs))
    return rms, None if exit_ns is None else (exit_ns - t0) / S


def test_follows_a_circle_and_a_straight_with_cubic_trajectories(rig):
    rig.add("1", "C")
    rig.add("2", "S")
    rig.wait_ready()
    travel, length = 8.0, 3.0
    t0s = {c: rig.trajectory(c, p, 0.0, length, travel) for c, p in (("1", "C"), ("2", "S"))}
    time.sleep(travel + 1.5)
    for car, path in (("1", "C"), ("2", "S")):
        rms, exit_s = track_errors(rig.cars[car], path, t0s[car], length)
        assert rms <= 0.01, f"car {car}: lateral RMS {rms * 1e3:.1f} mm"
        assert exit_s is not None and abs(exit_s - travel) <= 0.01 * travel, (car, exit_s)
        assert rig.cars[car].last_status().mode == "auto"
    summary = rig.summaries()
    assert all(s["deadline_hit"] > 0.9 and s["e2e_p50_ms"] < 20 for s in summary.values())


def test_watchdogs_stop_the_car(rig):
    rig.add("3", "C")  # loses its pose
    rig.add("4", "C")  # its reference expires
    rig.add("5", "C", emulator_args=("--status-hz", "0"))  # motor controller sends no status
    rig.add("6", "C")  # manual: deadman released, then commands stop coming
    rig.add("7", "C", agent_args=("--station", "st1"))  # refuses a foreign station
    rig.wait_ready()
    probe = can.Bus(interface="minicity", channel="car7")  # listens to car 7's bus
    for car in "3457":
        rig.cruise(car, "C", 0.3, valid_s=2.5 if car == "4" else 60)
    assert wait_until(lambda: all(rig.cars[c].speed() > 0.25 for c in "34"), 10)
    rig.cars["3"].relay = False  # mocap loses the car
    assert wait_until(lambda: rig.cars["3"].speed() < 0.01, 3), "car 3 did not stop"
    st = rig.cars["3"].last_status()
    assert st.mode == "stopping" and "pose_stale" in st.faults
    assert wait_until(lambda: rig.cars["4"].speed() < 0.01, 6), "car 4 did not stop"
    st4 = rig.cars["4"].last_status()
    assert st4.mode == "stopping" and "reference_stale" in st4.faults
    assert abs(st4.lateral_error) < 0.02  # it stopped along its path
    st5 = rig.cars["5"].last_status()
    assert st5.mode == "fault" and "can_status_stale" in st5.faults
    assert rig.cars["5"].speed() < 0.01
    # a station that is not car 7's: refused, the car stays where the reference takes it
    man = rig.link.publisher(MANUAL, car="7")
    for _ in range(20):
        man.put(ManualCommand(man.header(), "7", "st9", 0.0, 0.0, False, "manual"))
        time.sleep(0.02)
    assert rig.cars["7"].last_status().mode == "auto" and rig.cars["7"].speed() > 0.25
    # e-stop: every car brakes, within one control period on the bus
    try:
        while probe.recv(0.0) is not None:  # what car 7's bus carried so far
            pass
        est = rig.link.publisher(ESTOP)
        est.wait_matched(5)
        sent = time.time()
        est.put(EStop(est.header(), True, "test"))
        first_brake = None
        deadline = time.monotonic() + 2
        while first_brake is None and time.monotonic() < deadline:
            msg = probe.recv(0.5)
            if msg is not None and msg.is_extended_id and cf.decode(msg).name == (
                    "VESC_SET_CURRENT_BRAKE"):
                first_brake = msg.timestamp
    finally:
        probe.shutdown()
    assert first_brake is not None and first_brake - sent < 0.02
    assert wait_until(lambda: rig.cars["7"].speed() < 0.01, 3)
    assert rig.cars["7"].last_status().mode == "estop"
    summary7 = rig.summaries()["7"]
    assert summary7["rejected_inputs"] >= 20


def test_manual_mode_deadman_and_command_watchdog(rig):
    rig.add("8", "C", agent_args=("--station", "st1"))
    rig.wait_ready()
    man = rig.link.publisher(MANUAL, car="8")
    man.wait_matched(5)

    def drive(seconds: float, deadman: bool) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            man.put(ManualCommand(man.header(), "8", "st1", 0.3, 0.12, deadman, "manual"))
            time.sleep(0.02)

    drive(2.0, True)
    car = rig.cars["8"]
    assert car.speed() > 0.25 and car.last_status().mode == "manual"
    drive(1.0, False)  # deadman released: brake
    assert car.speed() < 0.01
    drive(1.5, True)
    assert car.speed() > 0.2
    stopped_sending = time.monotonic()
    assert wait_until(lambda: car.speed() < 0.01, 3)  # no fresh command: brake
    assert time.monotonic() - stopped_sending < 1.5
    assert "manual_stale" in car.last_status().faults


def test_garbage_on_every_input_is_counted_and_the_car_stays_safe(rig):
    rig.add("9", "C")
    rig.wait_ready()
    rig.cruise("9", "C", 0.3)
    car = rig.cars["9"]
    assert wait_until(lambda: car.speed() > 0.25, 10)
    session = rig.link.session
    keys = rig.link.keys
    junk = [os.urandom(50), b"{}", b'{"type": "trajectory"}', b"[1e999]", b"null"]
    for key in (keys.key(REFERENCE, car="9"), keys.key(MOCAP, body="car9"),
                keys.key(MANUAL, car="9"), keys.key(ESTOP)):
        pub = session.declare_publisher(key)
        for payload in junk:
            pub.put(payload)
    bus = can.Bus(interface="minicity", channel="car9")
    try:
        for arb, ext, data in ((0x901, True, b"\x00"), (0x555, False, b"\xff" * 8),
                               (0x300, False, b"\x00\x00\x00\x99"), (0x7F0901, True, b"")):
            bus.send(can.Message(arbitration_id=arb, is_extended_id=ext, data=data))
    finally:
        bus.shutdown()
    time.sleep(1.0)
    assert car.agent.returncode() is None and car.emulator.returncode() is None
    st = car.last_status()
    assert st.mode == "auto" and abs(st.lateral_error) < 0.02 and car.speed() > 0.25
    summary = rig.summaries()["9"]
    assert summary["bad_frames"] >= 4
    assert "dropped bad payload" in car.agent.stderr_tail(50)
