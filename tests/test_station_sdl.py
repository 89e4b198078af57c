"""The station's SDL side in this process: SDL's virtual joystick read through pygame's real
joystick API (mapping, unplugging, calibration), the keyboard through SDL events, and the
top-down view rendered off-screen and checked pixel by pixel."""

from __future__ import annotations

import math
from collections import Counter

import pytest

from driver_station.calibration import Calibration
from driver_station.devices import JoystickInput, KeyboardInput, load_pygame
from driver_station.mapping import (
    DEFAULT_MAPPING,
    Buttons,
    DeadmanInput,
    Mapping,
    PedalAxis,
    SteerAxis,
)
from driver_station.sdl_virtual import TimelinePlayer, VirtualJoystick, load_timeline
from driver_station.tracks import BodyState
from driver_station.view import OTHER, OWN, WARN, View, ViewState
from mainframe.mapfile import load_map
from minicity.errors import InputError

WHEEL = Mapping(
    device="test wheel",
    steer=SteerAxis(axis=0, left=-1.0, centre=0.0, right=1.0, dead_zone=0.0),
    throttle=PedalAxis(axis=1, rest=-1.0, full=1.0, dead_zone=0.0),
    brake=PedalAxis(axis=2, rest=-1.0, full=1.0, dead_zone=0.0),
    deadman=DeadmanInput(button=0),
    buttons=Buttons(manual=1, auto=2, estop=3),
)


@pytest.fixture(scope="module")
def pg():
    pygame = load_pygame(headless=True)
    yield pygame


def _pump(pg, device) -> None:
    for ev in pg.event.get():
        device.handle(ev)


@pytest.mark.hil
def test_a_virtual_wheel_reads_through_the_mapping_and_survives_unplugging(pg):
    vj = VirtualJoystick(3, 4, "test wheel", "wheel")
    try:
        pg.event.pump()
        dev = JoystickInput(pg, WHEEL, "wheel.yaml")
        assert dev.name == "test wheel"
        vj.set_axis(0, -0.5)  # half left
        vj.set_axis(1, 0.0)  # throttle half way
        vj.set_axis(2, -1.0)
        vj.set_button(0, True)
        vj.set_button(1, True)
        _pump(pg, dev)
        c = dev.read(0.02)
        assert c is not None and c.deadman and c.actions == ["manual"]
        assert c.steer == pytest.approx(0.5, abs=1e-3) and c.throttle == pytest.approx(0.5,
                                                                                       abs=1e-3)
        assert c.brake == 0.0
        _pump(pg, dev)
        assert dev.read(0.02).actions == []  # a held button is one press
        vj.close()  # unplugged
        _pump(pg, dev)
        assert dev.read(0.02) is None and dev.lost == 1
        vj = VirtualJoystick(3, 4, "test wheel", "wheel")  # plugged back in
        _pump(pg, dev)
        assert dev.read(0.02) is not None
    finally:
        vj.close()
        pg.event.get()


@pytest.mark.hil
def test_a_mapping_the_device_cannot_satisfy_is_refused(pg):
    vj = VirtualJoystick(2, 1, "small pad", "gamepad")
    try:
        pg.event.pump()
        with pytest.raises(InputError, match="has 2 axes, the mapping uses 3"):
            JoystickInput(pg, Mapping(**{**{f: getattr(WHEEL, f) for f in
                                              WHEEL.__struct_fields__}, "device": "small"}),
                          "wheel.yaml")
        with pytest.raises(InputError, match="no joystick named like 'G29'"):
            JoystickInput(pg, Mapping(steer=WHEEL.steer, throttle=WHEEL.throttle,
                                      deadman=WHEEL.deadman, device="G29"), "m.yaml")
    finally:
        vj.close()
        pg.event.get()


@pytest.mark.hil
def test_calibration_through_the_virtual_wheel(pg, tmp_path):
    """A timeline moves the wheel as a person would; the calibration reads the real device."""
    (tmp_path / "cal.yaml").write_text("""
name: calibration wheel
type: wheel
axes: 3
buttons: 4
steps:
  - {at: 0.0, axes: [0.05, 1.0, 1.0]}
  - {at: 1.2, axes: [0.9, 1.0, 1.0]}
  - {at: 1.6, axes: [-0.8, 1.0, 1.0]}
  - {at: 2.0, axes: [0.05, 1.0, 1.0]}
  - {at: 2.6, axes: [0.05, 1.0, -1.0]}
  - {at: 3.0, axes: [0.05, 1.0, 1.0]}
  - {at: 3.6, axes: [0.05, -1.0, 1.0]}
  - {at: 4.0, axes: [0.05, 1.0, 1.0]}
  - {at: 4.6, buttons: [3]}
""")
    player = TimelinePlayer(load_timeline(str(tmp_path / "cal.yaml")))
    try:
        pg.event.pump()
        dev = JoystickInput(pg, Mapping(steer=WHEEL.steer, throttle=WHEEL.throttle,
                                        deadman=WHEEL.deadman, device="calibration"), "-")
        cal = Calibration(DEFAULT_MAPPING, rest_s=1.0)
        t = 0.0
        while not cal.finished and t < 8.0:  # simulated time: the device is read as it is
            player.play(t)
            _pump(pg, dev)
            raw = dev.raw()
            assert raw is not None
            cal.feed(t, *raw)
            t += 0.02
        assert cal.step == "done", cal.prompt
        m = cal.result()
        assert m.steer.axis == 0 and m.steer.left == pytest.approx(0.9, abs=1e-3)
        assert m.steer.right == pytest.approx(-0.8, abs=1e-3)  # turned left first: left is +
        assert m.steer.centre == pytest.approx(0.05, abs=1e-3)
        assert (m.throttle.axis, m.brake.axis if m.brake else None) == (2, 1)
        assert m.throttle.rest == pytest.approx(1.0, abs=1e-3)
        assert m.throttle.full == pytest.approx(-1.0, abs=1e-3)
        assert m.deadman.button == 3
    finally:
        player.close()
        pg.event.get()


def test_a_bad_timeline_names_the_step(tmp_path):
    path = tmp_path / "t.yaml"
    path.write_text("axes: 2\nbuttons: 2\nsteps:\n  - {at: 0, buttons: [5]}\n")
    with pytest.raises(InputError, match=r"steps\[0\]\.buttons"):
        load_timeline(str(path))


def test_the_keyboard_drives_through_sdl_key_events(pg):
    kb = KeyboardInput(pg)

    def key(kind: int, k: int) -> None:
        pg.event.post(pg.event.Event(kind, key=k, mod=0, unicode="", scancode=0))
        for ev in pg.event.get():
            kb.handle(ev)

    key(pg.KEYDOWN, pg.K_UP)
    key(pg.KEYDOWN, pg.K_SPACE)
    key(pg.KEYDOWN, pg.K_LEFT)
    c = kb.read(0.2)
    assert c.throttle == 1.0 and c.deadman and c.steer == pytest.approx(0.5)
    assert kb.read(0.4).steer == 1.0
    key(pg.KEYUP, pg.K_LEFT)
    key(pg.KEYUP, pg.K_SPACE)
    c = kb.read(0.1)
    assert not c.deadman and c.steer == pytest.approx(0.6)


def test_the_view_shows_roads_cars_instruments_and_warnings(pg, tmp_path):
    road = load_map("roundabout")
    view = View(pg, road)
    screen = pg.Surface((960, 640))
    now = 10**18

    def body(name: str, path: str, s: float) -> BodyState:
        q = road.paths[path].pose(s)
        return BodyState(name, now, now, q.x, q.y, q.heading, 0.3)

    state = ViewState(car="7", station="st1", driver="ada", input="joystick", own_body="car7",
                      bodies=[body("car7", "P1", 2.2), body("car3", "P2", 4.2),
                              body("car4", "P1", 1.4), body("drone1", "P3", 2.5),
                              BodyState("car9", now, now, 1e11, -1e11, 0.0, 0.0)],  # far off
                      now_ns=now, speed=0.31, command_speed=0.35, steer=0.12, mode="manual",
                      intent="manual", deadman=True, pose_age_ms=8.0, status_age_ms=60.0,
                      command_hz=50.0, warnings=["E-STOP engaged (test)"])
    view.draw(screen, state)
    out = tmp_path / "view.png"
    pg.image.save(screen, str(out))
    img = pg.image.load(str(out))
    colours = Counter(tuple(img.get_at((x, y)))[:3] for x in range(0, 960, 2)
                      for y in range(0, 640, 2))
    assert len(colours) > 30
    assert colours[OWN] > 30 and colours[OTHER] > 30 and colours[WARN] > 10
    # the own car is drawn at the centre: followed
    assert tuple(img.get_at((480, 320)))[:3] in (OWN, (232, 232, 232), (28, 31, 36))
    near = Counter(tuple(img.get_at((480 + dx, 320 + dy)))[:3]
                   for dx in range(-8, 9) for dy in range(-8, 9))
    assert near[OWN] > 20
    assert math.isclose(view.scale, 200.0)
