"""Driver stations as real processes: `minicity drive` with SDL's virtual joystick (the real
joystick code path) and with the scripted human driver, commanding real agent processes whose
emulated cars are seen by a real mocap bridge; the session files and `minicity session report`.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from collections import Counter

import can
import pytest
from station_rig import Cars, S

from driver_station.mapping import load_mapping
from helpers import wait_until
from minicity.link import Link
from schemas import canframes as cf
from schemas.keys import ESTOP, MOCAP, RUN_CONTROL, STATUS
from schemas.mainframe import RunControl
from vehicle_agent.bodies import body_gap, corners

pytestmark = pytest.mark.hil  # real processes, Zenoh sessions or sockets

# The virtual wheel's axes: 0 steering (−1 left … 1 right), 1 throttle and 2 brake pedals
# (−1 released … 1 floored); buttons: 0 deadman, 1 take over, 2 hand back, 3 e-stop, 4 release,
# 5 screenshot (taken while driving).
WHEEL = """
name: virtual wheel
type: wheel
axes: 3
buttons: 6
steps:
  - {at: 0.0, axes: [0.0, -1.0, -1.0]}
  - {at: 0.3, buttons: [1]}
  - {at: 0.5, buttons: [0]}
  - {at: 1.0, axes: [0.0, 0.4, -1.0], buttons: [0]}
  - {at: 2.5, buttons: [0, 5]}
  - {at: 2.6, buttons: [0]}
  - {at: 3.5, axes: [0.0, 0.4, -1.0]}
  - {at: 5.0, axes: [0.0, -1.0, -1.0], buttons: [2]}
  - {at: 5.3}
  - {at: 5.8, buttons: [3]}
  - {at: 6.1}
  - {at: 6.8, buttons: [4]}
  - {at: 7.1}
"""
MAPPING = """
device: virtual wheel
steer: {axis: 0, left: -1.0, centre: 0.0, right: 1.0}
throttle: {axis: 1, rest: -1.0, full: 1.0}
brake: {axis: 2, rest: -1.0, full: 1.0}
deadman: {button: 0}
buttons: {manual: 1, auto: 2, estop: 3, estop_release: 4, screenshot: 5}
"""


@pytest.fixture
def cars(link_env, tmp_path, monkeypatch):
    monkeypatch.setenv("MINICITY_CAN_DIR", str(tmp_path / "can"))
    link_env.group.env["MINICITY_CAN_DIR"] = str(tmp_path / "can")
    with Link(link_env.config, "test", "stations") as link:
        yield Cars(link_env, link, tmp_path)


def _report(path) -> dict:
    """`minicity session report FILE --json`, as a user runs it."""
    out = subprocess.run([sys.executable, "-m", "lab.cli", "session", "report", str(path),
                          "--json"], capture_output=True, text=True, timeout=60,
                         env={**os.environ, "MPLBACKEND": "Agg"})
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


def test_wheel_drives_the_car_through_the_agent_and_a_foreign_station_is_refused(cars, tmp_path):
    (tmp_path / "wheel.yaml").write_text(WHEEL)
    (tmp_path / "mapping.yaml").write_text(MAPPING)
    # the same wheel without e-stop buttons (the stations' clocks differ by their start times)
    (tmp_path / "mapping9.yaml").write_text(MAPPING.replace(", estop: 3, estop_release: 4", ""))
    one = cars.add("1", "S", 0.5, station="st1")
    two = cars.add("2", "C", 0.0, station="st2")
    cars.start()
    frames: list[tuple[float, str, dict]] = []  # what car 1's motor controller is sent

    def on_frame(msg: can.Message) -> None:
        try:
            f = cf.decode(msg)
        except cf.FrameError:
            return
        frames.append((time.time(), f.name, f.signals))

    probe = can.Bus(interface="minicity", channel="car1")
    notifier = can.Notifier(probe, [on_frame], timeout=0.05)
    try:
        common = ("--virtual-joystick", str(tmp_path / "wheel.yaml"), "--duration", "8",
                  "--driver-alias", "tester")
        st1 = cars.station("st1", "1", *common, "--mapping", str(tmp_path / "mapping.yaml"),
                           "--screenshot", str(tmp_path / "screen.png"))
        # car 2's agent takes only st2
        st9 = cars.station("st9", "2", *common, "--mapping", str(tmp_path / "mapping9.yaml"))
        t0 = cars.ready_ns(st1)
        cars.ready_ns(st9)
        # garbage on every key the stations listen to: counted, never fatal
        session = cars.link.session
        keys = cars.link.keys
        junk = [os.urandom(40), b"{}", b'{"header": 1}', b"[1e999]"]
        for key in (keys.key(MOCAP, body="car1"), keys.key(STATUS, car="1"), keys.key(ESTOP)):
            pub = session.declare_publisher(key)
            for payload in junk:
                pub.put(payload)
            pub.undeclare()
        assert cars.net.group.wait(st1, 30) == 0, st1.stderr_tail()
        assert cars.net.group.wait(st9, 30) == 0, st9.stderr_tail()
    finally:
        notifier.stop()
        probe.shutdown()

    def at(t: float) -> int:
        return t0 + int(t * S)

    # throttle with the deadman held: manual mode, the car accelerates along the straight
    assert one.modes(at(1.2), at(3.5)) == {"manual"}
    assert max(one.speeds(at(2.0), at(3.6))) > 0.3
    moving = [f for f in frames if f[1] == "VESC_SET_RPM" and at(1.0) / S <= f[0] <= at(3.5) / S]
    assert moving and max(f[2]["ERPM"] for f in moving) > 1000
    # deadman released (throttle still floored): brake frames, the car stops within 1 s
    braking = [f for f in frames if f[1] == "VESC_SET_CURRENT_BRAKE"
               and at(3.6) / S <= f[0] <= at(4.8) / S]
    assert len(braking) > 20
    assert max(one.speeds(at(4.5), at(5.0))) < 0.01
    # handed back to automation (no reference: idle), e-stop, released
    assert one.modes(at(5.5), at(5.8)) == {"idle"}
    assert "estop" in one.modes(at(5.9), at(6.8))
    assert one.modes(at(7.2), at(8.0)) == {"idle"}
    assert one.distance() > 0.5
    # the foreign station: its car never moved, the agent refused, the station said so
    assert max(t.v for _, t in two.truth) < 0.01
    assert "manual" not in two.modes(0, at(9.0))
    assert any(any("refuses station st9" in w for w in s.warnings)
               for s in cars.stations["st9"])
    assert cars.stop_agent("2")["rejected_inputs"] > 100
    # bad input was counted; the session and its summary
    assert st1.last_json()["bad_inputs"] >= 8
    rep = _report(tmp_path / "st1.mcap")
    assert rep["driver"] == "tester" and rep["car"] == "1" and rep["input"] == "joystick"
    assert 7.5 <= rep["duration_s"] <= 10.0
    assert rep["distance_m"] == pytest.approx(one.distance(), abs=0.1)
    assert rep["stops"] >= 1 and rep["speed"]["max"] > 0.3 and rep["estops"] >= 1
    assert rep["commands"] > 150 and rep["min_gap_m"] is not None  # car 2 is seen
    assert (tmp_path / "st1.png").stat().st_size > 0  # the report's plot, beside the session
    _check_screenshot(tmp_path / "screen.png")


def _check_screenshot(png) -> None:
    """Not blank: many colours, the own car's orange among them."""
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    import pygame

    img = pygame.image.load(str(png))
    w, h = img.get_size()
    assert (w, h) == (960, 640)
    colours = Counter(tuple(img.get_at((x, y)))[:3] for x in range(0, w, 3)
                      for y in range(0, h, 3))
    assert len(colours) > 20
    assert any(abs(r - 255) < 8 and abs(g - 140) < 8 and b < 10 for r, g, b in colours)
    # taken while driving: the mode says so, in its colour
    assert any(abs(r - 96) < 6 and abs(g - 208) < 6 and abs(b - 128) < 6 for r, g, b in colours)


def test_scripted_human_follows_a_car_through_the_station(cars, tmp_path):
    """As an experiment runs it: held braked until the run's start, off at its epoch + 1 s,
    following a car round the ring, done when the run stops."""
    lead = cars.add("3", "C", 1.3)
    human = cars.add("4", "C", 0.0, station="st4")
    cars.start()
    st = cars.station("st4", "4", "--input", "script", "--path", "C", "--seed", "3",
                      "--start-s", "1.0", "--driver-alias", "hdm-3", "--scenario", "follow")
    ready = cars.ready_ns(st)
    run = cars.link.publisher(RUN_CONTROL)
    assert run.wait_matched(10)
    time.sleep(1.5)
    epoch = time.time_ns()
    run.put(RunControl(run.header(), "start", 1, 3, epoch))
    cars.cruise("3", "C", 0.2)
    t0 = epoch + 1 * S  # when it may drive
    assert wait_until(lambda: any(s.leader == "3" for s in cars.stations["st4"]), 10)
    time.sleep(max(0.0, (t0 + 10 * S - time.time_ns()) / S))
    run.put(RunControl(run.header(), "stop", 1, 3, epoch))
    assert cars.net.group.wait(st, 20) == 0, st.stderr_tail()
    end = t0 + 10 * S
    assert human.modes(ready + S, end) == {"manual"}
    assert max(human.speeds(ready + S // 2, t0)) < 0.01  # held until its start
    gaps, speeds = [], []
    with cars.lock:
        truth3 = list(lead.truth)
        truth4 = list(human.truth)
    j = 0
    for rx, t in truth4:
        while j + 1 < len(truth3) and truth3[j + 1][0] <= rx:
            j += 1
        o = truth3[j][1]
        gaps.append(body_gap(corners(t.x, t.y, t.yaw), corners(o.x, o.y, o.yaw)))
        if t0 + 6 * S <= rx <= end:
            speeds.append(t.v)
    assert min(gaps) > 0.03, "the scripted human came too close"
    assert human.distance() > 1.5
    assert sum(speeds) / len(speeds) == pytest.approx(0.2, abs=0.06)  # it follows the leader
    rep = _report(tmp_path / "st4.mcap")
    assert rep["input"] == "script" and rep["scenario"] == "follow"
    assert rep["collisions"] == 0 and rep["min_gap_m"] > 0.03
    assert rep["zones"]["north"]["entries"] >= 1 and rep["zones"]["north"]["time_s"] > 2.0
    assert (tmp_path / "st4.png").is_file()


def test_a_bad_mapping_file_is_one_line_naming_file_and_field(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("steer: {axis: left}\nthrottle: {axis: 1}\n")
    out = subprocess.run([sys.executable, "-m", "lab.cli", "drive", "--car", "1",
                          "--station", "st1", "--map", "roundabout", "--mapping", str(bad),
                          "--headless"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and str(bad) in lines[0] and "steer.axis" in lines[0], out.stderr


def test_calibration_in_the_station_writes_a_mapping_file(link_env, tmp_path):
    (tmp_path / "cal.yaml").write_text("""
name: lab wheel
type: wheel
axes: 3
buttons: 6
steps:
  - {at: 0.0, axes: [0.05, 1.0, 1.0]}
  - {at: 2.4, axes: [0.9, 1.0, 1.0]}
  - {at: 2.8, axes: [-0.8, 1.0, 1.0]}
  - {at: 3.2, axes: [0.05, 1.0, 1.0]}
  - {at: 3.8, axes: [0.05, 1.0, -1.0]}
  - {at: 4.2, axes: [0.05, 1.0, 1.0]}
  - {at: 4.8, axes: [0.05, -1.0, 1.0]}
  - {at: 5.2, axes: [0.05, 1.0, 1.0]}
  - {at: 5.8, buttons: [3]}
  - {at: 6.0}
""")
    out = tmp_path / "lab-wheel.yaml"
    st = link_env.spawn("station", "drive", "--car", "5", "--station", "st5", "--map",
                        "roundabout", "--headless", "--calibrate", "--mapping", str(out),
                        "--virtual-joystick", str(tmp_path / "cal.yaml"), "--duration", "6.5",
                        "--session-out", str(tmp_path / "cal.mcap"))
    assert link_env.group.wait(st, 30) == 0, st.stderr_tail()
    lines = [json.loads(ln) for ln in st.stdout().splitlines() if ln.startswith("{")]
    steps = [ln["calibration"] for ln in lines if "calibration" in ln]
    assert steps == ["rest", "steer", "throttle", "brake", "deadman", "done"]
    assert any(ln.get("calibrated") == str(out) for ln in lines)
    m = load_mapping(out)
    assert (m.device, m.steer.axis, m.throttle.axis, m.deadman.button) == ("lab wheel", 0, 2, 3)
    assert m.brake is not None and m.brake.axis == 1
    assert m.steer.left == pytest.approx(0.9, abs=1e-3)
