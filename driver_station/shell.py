"""The station process around its cores: Zenoh brings every mocap pose, the car's status, the
e-stop and the runner's start/stop; once a command period (`tick`) it reads the driver (device
or driver model), shapes the command, publishes it, records the session and draws the window
— in hil from a loop of its own (`run`), in sim on the virtual clock (`start`, headless).

Zenoh's callbacks only update the cores under a lock and queue what they received for the
session log; everything the driver does happens in the loop's thread (SDL wants its events
and its window in one thread).
"""

from __future__ import annotations

import json
import logging
import math
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

import msgspec

from driver_station.calibration import Calibration
from driver_station.controls import Action, Controls
from driver_station.devices import JoystickInput, KeyboardInput, key_actions
from driver_station.mapping import Mapping, Reader, save_mapping, shaper_params
from driver_station.script import SEEN_MAX_AGE_NS, ScriptedSeat
from driver_station.sdl_virtual import TimelinePlayer
from driver_station.sessionlog import SessionLog
from driver_station.shaper import Shaped, Shaper
from driver_station.station import StationCore
from driver_station.tracks import Tracks
from driver_station.view import View, ViewState
from mainframe.roadmap import RoadMap
from minicity.clock import Timer
from minicity.geometry import quaternion_yaw
from minicity.link import Link
from schemas import codec
from schemas.keys import ESTOP, MANUAL, MOCAP, RUN_CONTROL, SCENE, STATION_STATUS, STATUS
from schemas.mainframe import RunControl
from schemas.station import StationStatus
from schemas.vehicle import EStop, ManualCommand, MocapPose, MocapScene, VehicleStatus

log = logging.getLogger("minicity.station")
NS = 1_000_000_000
STATUS_PERIOD_NS = 500_000_000  # StationStatus at 2 Hz
BRAKE_ON_EXIT_S = 0.2  # [s] of deadman-released commands before the station goes


@dataclass
class Options:
    car: str
    station: str
    body: str
    input: str  # joystick | keyboard | script
    driver: str
    scenario: str
    rate_hz: float
    duration_s: float | None
    take_over: bool
    start_s: float | None  # scripted: drive from the run's epoch + this
    screenshot: Path | None
    render_hz: float  # window frames per second


class StationShell:
    def __init__(self, opts: Options, link: Link, road: RoadMap, session: SessionLog,
                 pygame: ModuleType | None, screen: Any,
                 device: JoystickInput | KeyboardInput | None, mapping: Mapping,
                 script: ScriptedSeat | None = None, calibrate_to: Path | None = None,
                 player: TimelinePlayer | None = None) -> None:
        self.o = opts
        self.link = link
        self.road = road
        self.session = session
        self.pg = pygame
        self.lock = threading.Lock()
        self.tracks = Tracks()
        self.core = StationCore(opts.car, opts.station)
        self.shaper = Shaper(shaper_params(mapping))
        self.script = script
        self.player = player
        self.stop = threading.Event()
        self.keys = link.keys
        self._keymap = key_actions(pygame) if pygame is not None else {}
        self.device = device
        self.calibration = Calibration(mapping) if calibrate_to is not None else None
        self.calibrate_to = calibrate_to
        self._prompt = ""
        self.screen = screen
        self.view = View(pygame, road) if pygame is not None and screen is not None else None
        self.clock = link.clock
        self._t0_ns = 0
        self._ticks = 0
        self._next_status = 0
        self._render_every = 0
        self._timer: Timer | None = None
        self.screenshots = 0  # taken by the driver (key or button)
        self._last_shaped = Shaped(0.0, 0.0, False)
        self.manual = link.publisher(MANUAL, car=opts.car)
        self.estop = link.publisher(ESTOP)
        self.status_pub = link.publisher(STATION_STATUS, station=opts.station)
        # its own car's every pose; the others from the 20 Hz scene (every body in one
        # message: at 60 bodies their poses would be 6,000 messages a second)
        self.subscriptions = [link.subscribe(MOCAP, self.on_mocap, body=opts.body),
                              link.subscribe(SCENE, self.on_scene),
                              link.subscribe(STATUS, self.on_status, car=opts.car),
                              link.subscribe(ESTOP, self.on_estop)]
        if opts.start_s is not None:
            self.subscriptions.append(link.subscribe(RUN_CONTROL, self.on_run))

    # --- Zenoh callbacks (never raise: Link counts and logs what does) -------------------
    def on_mocap(self, m: MocapPose) -> None:
        now = self.clock.now_ns()
        if m.tracked:
            yaw = quaternion_yaw(m.qx, m.qy, m.qz, m.qw)
            with self.lock:
                self.tracks.on_pose(m.body, m.capture_ns, m.x, m.y, yaw, now)
                if m.body == self.o.body:
                    self.core.on_pose(m.capture_ns)
        self.session.record(self.keys.key(MOCAP, body=m.body), codec.encode(m), now)

    def on_scene(self, scene: MocapScene) -> None:
        now = self.clock.now_ns()
        with self.lock:
            for b in scene.bodies:
                if b.body != self.o.body:
                    self.tracks.on_state(b.body, b.capture_ns, b.x, b.y, b.yaw, b.v, now)
        self.session.record(self.keys.key(SCENE, bridge=scene.header.source.rpartition("/")[2]),
                            codec.encode(scene), now)

    def on_status(self, st: VehicleStatus) -> None:
        now = self.clock.now_ns()
        with self.lock:
            self.core.on_status(st, now)
        self.session.record(self.keys.key(STATUS, car=self.o.car), codec.encode(st), now)

    def on_estop(self, e: EStop) -> None:
        with self.lock:
            self.core.on_estop(e.engaged, e.reason)
        self.session.record(self.keys.key(ESTOP), codec.encode(e), self.clock.now_ns())

    def on_run(self, rc: RunControl) -> None:
        if self.script is None:
            return
        with self.lock:
            started = self.script.epoch_ns is not None
            if rc.command == "start":
                self.script.epoch_ns = rc.epoch_ns
        if rc.command == "stop" and started:
            log.info("run %d stopped: the session ends", rc.run)
            self.stop.set()

    # --- the loop -------------------------------------------------------------------
    def begin(self) -> int:
        """Before the first period: take the car over if asked (the scripted driver always
        does); the session's start time."""
        o = self.o
        self._render_every = max(1, round(o.rate_hz / o.render_hz)) if self.view else 0
        self._t0_ns = self.clock.now_ns()
        if o.take_over or o.input == "script":
            self.core.on_action("manual", self._t0_ns)
        return self._t0_ns

    def tick(self, dt: float) -> bool:
        """One command period, `dt` after the last: False once the session ends."""
        o = self.o
        now_ns = self.clock.now_ns()
        if self.stop.is_set() or (o.duration_s is not None
                                  and now_ns - self._t0_ns >= o.duration_s * NS):
            return False
        actions = self._events()
        if "quit" in actions:
            return False
        shaped = self._drive(now_ns, dt, actions)
        with self.lock:
            for a in actions:
                self.core.on_action(a, now_ns)
            out = self.core.step(now_ns, shaped)
        if out.command is not None:
            c = out.command
            self._publish(ManualCommand(self.manual.header(), o.car, o.station, c.speed,
                                        c.steer, c.deadman, c.request))
        if out.estop is not None:
            reason = f"station {o.station}: driver"
            msg = EStop(self.estop.header(), out.estop, reason)
            self.estop.put(msg)
            self.session.record(self.estop.key, codec.encode(msg), self.clock.now_ns())
        if now_ns >= self._next_status:
            self._next_status = now_ns + STATUS_PERIOD_NS
            self._publish_status(now_ns)
        if self._render_every and self._ticks % self._render_every == 0:
            self._render(now_ns)
        if self.view is not None:
            for a in actions:
                if a in ("zoom_in", "zoom_out"):
                    self.view.zoom(1.25 if a == "zoom_in" else 0.8)
        if "screenshot" in actions:
            self.save_screenshot(self.o.screenshot or Path(
                f"station-{o.station}-{time.strftime('%Y%m%d-%H%M%S')}.png"))
            self.screenshots += 1
        self._ticks += 1
        return True

    def run(self, stop: threading.Event) -> None:
        """The wall clock's driver (hil): SDL wants its events and its window in one thread,
        so the periods run in this one."""
        o = self.o
        period = 1.0 / o.rate_hz
        t0 = self.begin()
        print(json.dumps({"station": o.station, "car": o.car, "ready": True, "t0_ns": t0}),
              flush=True)
        next_tick = last = time.monotonic()
        while not stop.is_set():
            mono = time.monotonic()
            dt, last = mono - last, mono
            if not self.tick(dt):
                break
            next_tick += period
            wait = next_tick - time.monotonic()
            if wait < -0.2:  # far behind (the machine stalled): do not catch up in a burst
                next_tick = time.monotonic()
            elif wait > 0:
                time.sleep(wait)
        self._brake_and_leave()

    def start(self) -> None:
        """On the clock (sim, headless): a period every 1/rate; at the end, braked."""
        period_ns = round(NS / self.o.rate_hz)
        self.begin()
        self._timer = self.clock.every(period_ns, self._clocked, period_ns / NS,
                                       first_ns=self.clock.now_ns())

    def _clocked(self, dt: float) -> None:
        if not self.tick(dt) and self._timer is not None:
            self._timer.cancel()
            self._timer = None
            self._leave_on_clock(self.clock.now_ns() + round(BRAKE_ON_EXIT_S * NS))

    def _leave_on_clock(self, until_ns: int) -> None:
        if self.core.intent != "manual" or self.clock.now_ns() >= until_ns:
            return
        self._brake_command()
        self.clock.call_after(1.0 / self.o.rate_hz, self._leave_on_clock, until_ns)

    def halt(self) -> None:
        if self._timer is not None:
            self._timer.cancel()

    def _events(self) -> list[Action]:
        """SDL events → actions (keys, window close), and the device's own bookkeeping."""
        actions: list[Action] = []
        pg = self.pg
        if pg is None:
            return actions
        if self.player is not None:
            self.player.play((self.clock.now_ns() - self._t0_ns) / NS)
        for ev in pg.event.get():
            if ev.type == pg.QUIT:
                actions.append("quit")
            elif ev.type == pg.KEYDOWN and ev.key in self._keymap:
                actions.append(self._keymap[ev.key])
            if self.device is not None:
                self.device.handle(ev)
        return actions

    def _drive(self, now_ns: int, dt: float, actions: list[Action]) -> Shaped:
        """This period's speed and angle: from the device, or from the driver model."""
        if self.o.input == "script":
            shaped = self._script(now_ns)
        elif self.calibration is not None:
            shaped = self._calibrate(now_ns)
        else:
            controls = self.device.read(dt) if self.device is not None else None
            with self.lock:
                self.core.device_ok = controls is not None
                measured = self._measured(now_ns)
            if controls is None:
                controls = Controls()  # the device is gone: deadman released, brake
            actions.extend(controls.actions)
            shaped = self.shaper.step(controls, dt, measured)
        self._last_shaped = shaped
        return shaped

    def _measured(self, now_ns: int) -> float | None:
        """The car's speed [m/s]: its status when fresh, else from mocap (lock held)."""
        st = self.core.status
        if st is not None and self.core.status_fresh(now_ns):
            return st.v
        own = self.tracks.get(self.o.body)
        if own is not None and now_ns - own.t_ns <= SEEN_MAX_AGE_NS:
            return own.v
        return None

    def _script(self, now_ns: int) -> Shaped:
        assert self.script is not None
        with self.lock:
            seat = self.script.step(now_ns, list(self.tracks.bodies.values()))
        return self.shaper.direct(seat.speed, seat.steer, seat.deadman)

    def _calibrate(self, now_ns: int) -> Shaped:
        cal = self.calibration
        assert cal is not None and isinstance(self.device, JoystickInput)
        raw = self.device.raw()
        if raw is not None:
            cal.feed((now_ns - self._t0_ns) / NS, *raw)
        if cal.prompt != self._prompt:
            self._prompt = cal.prompt
            print(json.dumps({"station": self.o.station, "calibration": cal.step,
                              "prompt": cal.prompt}), flush=True)
        if cal.step == "failed":
            raise CalibrationFailedError(cal.reason)
        if cal.step == "done":
            mapping = cal.result()
            if not mapping.device:  # the next session opens the same device
                mapping = msgspec.structs.replace(mapping, device=self.device.name)
            assert self.calibrate_to is not None
            save_mapping(mapping, self.calibrate_to)
            self.device.mapping = mapping
            self.device.reader = Reader(mapping)
            self.shaper = Shaper(shaper_params(mapping))
            self.calibration = None
            self._prompt = ""
            print(json.dumps({"station": self.o.station, "calibrated": str(self.calibrate_to)}),
                  flush=True)
        return Shaped(0.0, 0.0, False)

    def _publish(self, cmd: ManualCommand) -> None:
        self.manual.put(cmd)
        self.session.record(self.manual.key, codec.encode(cmd), self.clock.now_ns())

    def _publish_status(self, now_ns: int) -> None:
        o = self.o
        with self.lock:
            core = self.core
            st = core.status
            d = self.script.decision if self.script is not None else None
            leader = d.leader if d is not None else None
            msg = StationStatus(
                self.status_pub.header(), o.station, o.car, o.input,  # type: ignore[arg-type]
                o.driver, o.scenario, self.session.start_ns, core.intent,
                st.mode if st is not None else "", self._last_shaped.deadman,
                self._last_shaped.speed, self._last_shaped.steer, core.command_rate(now_ns),
                core.pose_age_ms(now_ns), core.warnings(now_ns),
                leader.id if leader is not None else "",
                leader.gap if leader is not None and math.isfinite(leader.gap) else None)
        self.status_pub.put(msg)
        self.session.record(self.status_pub.key, codec.encode(msg), self.clock.now_ns())

    # --- the window -----------------------------------------------------------------
    def _render(self, now_ns: int) -> None:
        if self.view is None or self.pg is None:
            return
        o = self.o
        with self.lock:
            core = self.core
            st = core.status
            fresh = core.status_fresh(now_ns)
            own = self.tracks.get(o.body)
            speed = st.v if st is not None and fresh else (own.v if own is not None else None)
            note = ""
            if self.script is not None:
                d = self.script.decision
                ld = d.leader if d is not None else None
                note = "scripted driver: " + (
                    "waiting for its start" if not self.script.started(now_ns) else
                    f"following {ld.id} at {ld.gap:.2f} m" if ld is not None else "free road")
            state = ViewState(
                car=o.car, station=o.station, driver=o.driver, input=o.input, own_body=o.body,
                bodies=list(self.tracks.bodies.values()), now_ns=now_ns, speed=speed,
                command_speed=self._last_shaped.speed, steer=self._last_shaped.steer,
                max_steer=self.shaper.params.max_steer,
                mode=st.mode if st is not None and fresh else "", intent=core.intent,
                deadman=self._last_shaped.deadman, reverse=self.shaper.reverse,
                pose_age_ms=core.pose_age_ms(now_ns), status_age_ms=core.status_age_ms(now_ns),
                command_hz=core.command_rate(now_ns), warnings=core.warnings(now_ns),
                note=note, prompt=self._prompt)
        try:
            self.view.draw(self.screen, state)
            self.pg.display.flip()
        except (self.pg.error, OverflowError, ValueError, TypeError) as exc:
            # what is drawn comes off the wire: a frame it cannot draw is skipped, not fatal
            self.link.ratelog.warning("render", "could not draw the view: %s", exc)

    def save_screenshot(self, path: Path) -> None:
        if self.screen is None or self.pg is None:
            return
        self._render(self.clock.now_ns())
        path.parent.mkdir(parents=True, exist_ok=True)
        self.pg.image.save(self.screen, str(path))
        log.info("screenshot %s", path)

    def _brake_and_leave(self) -> None:
        """Leave the car braked: deadman released for a moment (the agent's watchdog then
        keeps braking in manual mode); never hand it back to automation unasked."""
        if self.core.intent != "manual":
            return
        end = time.monotonic() + BRAKE_ON_EXIT_S
        while time.monotonic() < end:
            self._brake_command()
            time.sleep(1.0 / self.o.rate_hz)

    def _brake_command(self) -> None:
        self._publish(ManualCommand(self.manual.header(), self.o.car, self.o.station, 0.0,
                                    self._last_shaped.steer, False, "manual"))

    def bad_inputs(self) -> int:
        """Payloads on the station's keys that did not decode or were too large."""
        return sum(s.stats.bad_payload + s.stats.oversize for s in self.subscriptions)


class CalibrationFailedError(Exception):
    """The driver did not move a control the calibration needs."""
