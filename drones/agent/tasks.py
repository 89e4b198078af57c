"""The commands an aerial agent carries out, one state machine each.

A task is ticked by the core (on every input and at the agent's loop rate) and answers None
while it runs or `Done` when it is over. It asks the autopilot for things through
`core.call` (once per label, under the MAVLink command protocol) and sends targets through
`core.setpoint`. A task that needed a mode (GUIDED for flying to targets, LAND, RTL) and
sees the autopilot leave it — a failsafe, a pilot, a ground station — fails saying so: the
agent never fights the autopilot's own decisions.

`refusal` holds the checks made before a command is accepted; what the autopilot refuses
later (e.g. arming without a position estimate) fails the task with the autopilot's reason.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar, Literal

from pymavlink.dialects.v20 import ardupilotmega as mav

from drones.agent.core import AerialCore, Caller, SendSetpoint
from drones.frames import Vec3
from drones.modes import COPTER_MODES, Mode
from schemas.aerial import (
    DroneCommand,
    Follow,
    GoTo,
    Hold,
    Land,
    LandOnCar,
    Outcome,
    Return,
    TakeOff,
)

NS = 1_000_000_000
CUSTOM = float(mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
ARRIVE_M = 0.05  # [m] at a way point (the rendezvous point)
PAD_M = 0.02  # [m] over a pad before landing on it (LAND holds where it starts)
HEIGHT_M = 0.03  # [m] at the takeoff height


@dataclass(frozen=True, slots=True)
class Done:
    outcome: Literal["completed", "failed"]
    reason: str = ""
    error_m: float | None = None
    wait_s: float | None = None
    flight_s: float | None = None


def _xy(a: Vec3, x: float, y: float) -> float:
    return math.hypot(a.x - x, a.y - y)


class Task(Caller):
    kind: ClassVar[str] = ""

    def __init__(self, cmd: DroneCommand, now_ns: int) -> None:
        super().__init__()
        self.cmd = cmd
        self.accepted_ns = now_ns
        self.phase = "start"
        self.deadline_ns = now_ns + 60 * NS
        self.mode_held: Mode | None = None
        self.sent_ns = 0  # last target sent

    def start(self, core: AerialCore, now_ns: int) -> None:
        """Called once on acceptance (before the first tick)."""

    def tick(self, core: AerialCore, now_ns: int) -> Done | None:
        raise NotImplementedError

    def end(self, core: AerialCore, outcome: Outcome, now_ns: int) -> None:
        """Called once when the task is over (completed, failed or canceled)."""

    # --- helpers -----------------------------------------------------------------------
    def flown_s(self, now_ns: int) -> float:
        return (now_ns - self.accepted_ns) / NS

    def need_mode(self, core: AerialCore, mode: Mode, now_ns: int) -> Done | bool:
        """True once the autopilot is in `mode` (asking for it once), False while waiting,
        Done(failed) if it refuses, or if it left the mode after this task had it."""
        name = COPTER_MODES[mode]
        if self.mode_held == mode:
            if core.ap.mode != mode:
                return Done("failed", f"the autopilot left {name} for {core.ap.mode_name}")
            return True
        if core.ap.mode == mode:
            self.mode_held = mode
            return True
        c = core.call(self, f"mode {name}", mav.MAV_CMD_DO_SET_MODE, (CUSTOM, float(mode)),
                      now_ns)
        if c is None or c.result is None:
            return False
        if not c.ok:
            return Done("failed", c.why())
        self.mode_held = mode
        return True

    def airborne(self, core: AerialCore) -> Done | None:
        if not core.ap.armed:
            return Done("failed", "the autopilot disarmed")
        if not core.flying():
            return Done("failed", "the drone is on the ground")
        return None

    def send(self, core: AerialCore, sp: SendSetpoint, now_ns: int, every_tick: bool = False
             ) -> None:
        """Send `sp` now if it is new or due again (held targets are renewed)."""
        last = core.last_setpoint
        if every_tick or last != sp or now_ns - self.sent_ns >= core.p.setpoint_period_s * NS:
            core.setpoint(sp, now_ns)
            self.sent_ns = now_ns

    def late(self, now_ns: int, what: str) -> Done | None:
        if now_ns > self.deadline_ns:
            return Done("failed", f"{what} after {self.flown_s(now_ns):.1f} s")
        return None


def _fly(task: Task, core: AerialCore, now_ns: int) -> Done | None | Literal[True]:
    """GUIDED and airborne (True), still asking (None), or why not (Done)."""
    st = task.need_mode(core, Mode.GUIDED, now_ns)
    if st is not True:
        return st or None
    return task.airborne(core) or True


class TakeOffTask(Task):
    kind = "takeoff"

    def start(self, core: AerialCore, now_ns: int) -> None:
        assert isinstance(self.cmd, TakeOff)
        self.deadline_ns = now_ns + int((self.cmd.height / core.p.climb_speed + 10.0) * NS)

    def tick(self, core: AerialCore, now_ns: int) -> Done | None:
        assert isinstance(self.cmd, TakeOff)
        h = self.cmd.height
        st = self.need_mode(core, Mode.GUIDED, now_ns)
        if st is not True:
            return st or None
        if "takeoff" not in self.calls and not core.ap.armed:
            self.phase = "arming"
            c = core.call(self, "arming", mav.MAV_CMD_COMPONENT_ARM_DISARM, (1.0,), now_ns)
            if c is None or c.result is None:
                return None
            if not c.ok:
                return Done("failed", c.why())
        c = core.call(self, "takeoff", mav.MAV_CMD_NAV_TAKEOFF, (0.0,) * 6 + (h,), now_ns)
        if c is None or c.result is None:
            self.phase = "takeoff"
            return None
        if not c.ok:
            return Done("failed", c.why())
        self.phase = "climb"
        if not core.ap.armed:
            return Done("failed", "the autopilot disarmed during the takeoff")
        pos = core.position(now_ns)
        if pos is not None and abs(pos.z - h) <= HEIGHT_M and abs(core.ap.vz) <= 0.1:
            return Done("completed", error_m=abs(pos.z - h), flight_s=self.flown_s(now_ns))
        return self.late(now_ns, f"at {pos.z if pos else float('nan'):.2f} m of {h:.2f} m")


class GoToTask(Task):
    kind = "goto"

    def _target(self) -> SendSetpoint:
        assert isinstance(self.cmd, GoTo)
        return SendSetpoint(self.cmd.x, self.cmd.y, self.cmd.z, yaw=self.cmd.yaw)

    def start(self, core: AerialCore, now_ns: int) -> None:
        c = self.cmd
        assert isinstance(c, GoTo)
        pos = core.position(now_ns) or Vec3(c.x, c.y, c.z)
        dist = math.dist(pos, (c.x, c.y, c.z))
        self.deadline_ns = now_ns + int((1.5 * dist / core.p.speed + 10.0) * NS)
        if core.ap.mode == Mode.GUIDED:  # already flying it: the target goes out at once
            self.mode_held = Mode.GUIDED
            self.send(core, self._target(), now_ns)

    def tick(self, core: AerialCore, now_ns: int) -> Done | None:
        c = self.cmd
        assert isinstance(c, GoTo)
        st = _fly(self, core, now_ns)
        if st is not True:
            return st
        self.phase = "transit"
        self.send(core, self._target(), now_ns)
        pos = core.position(now_ns)
        if pos is None:
            return self.late(now_ns, "no position estimate")
        dist = math.dist(pos, (c.x, c.y, c.z))
        if dist <= c.tolerance and core.speed() <= core.p.arrive_speed:
            return Done("completed", error_m=dist, flight_s=self.flown_s(now_ns))
        return self.late(now_ns, f"still {dist:.2f} m away")


class FollowTask(Task):
    kind = "follow"

    def start(self, core: AerialCore, now_ns: int) -> None:
        assert isinstance(self.cmd, Follow)
        core.want(self.cmd.body)
        self.deadline_ns = 2**62

    def tick(self, core: AerialCore, now_ns: int) -> Done | None:
        c = self.cmd
        assert isinstance(c, Follow)
        st = _fly(self, core, now_ns)
        if st is not True:
            return st
        track = core.tracks.get(c.body)
        if track is None or not track.poses:
            self.phase = "waiting"
            if now_ns - self.accepted_ns > NS:
                return Done("failed", f"no pose of {c.body} on mocap/{c.body}")
            return None
        age = track.age_s(now_ns)
        if age > core.p.body_timeout_s:
            return Done("failed", f"lost {c.body}: no pose for {age:.1f} s")
        self.phase = "tracking"
        p = track.predict(now_ns)
        z = min(core.p.max_height, max(core.p.min_height, p.z + c.dz))
        sp = SendSetpoint(p.x + c.dx, p.y + c.dy, z, track.vx, track.vy,
                          track.vz if z == p.z + c.dz else 0.0, velocity=True)
        self.send(core, sp, now_ns, every_tick=True)
        if c.duration_s and self.flown_s(now_ns) >= c.duration_s:
            pos = core.position(now_ns)
            err = math.dist(pos, (sp.x, sp.y, sp.z)) if pos else None
            return Done("completed", error_m=err, flight_s=self.flown_s(now_ns))
        return None

    def end(self, core: AerialCore, outcome: Outcome, now_ns: int) -> None:
        assert isinstance(self.cmd, Follow)
        core.unwant(self.cmd.body)
        if outcome == "failed":
            _hold_here(core, now_ns)


class LandTask(Task):
    kind = "land"

    def start(self, core: AerialCore, now_ns: int) -> None:
        c = self.cmd
        assert isinstance(c, Land)
        pos = core.position(now_ns) or Vec3(core.ap.x, core.ap.y, core.ap.z)
        self.pad = (c.x, c.y) if c.x is not None and c.y is not None else (pos.x, pos.y)
        self.height = max(core.p.min_height, pos.z)
        dist = _xy(pos, *self.pad)
        self.transit = c.x is not None and c.y is not None and dist > PAD_M
        self.deadline_ns = now_ns + int((1.5 * dist / core.p.speed
                                         + 1.5 * pos.z / core.p.land_speed + 15.0) * NS)

    def tick(self, core: AerialCore, now_ns: int) -> Done | None:
        if self.transit:
            st = _fly(self, core, now_ns)
            if st is not True:
                return st
            self.phase = "transit"
            self.send(core, SendSetpoint(*self.pad, self.height), now_ns)
            pos = core.position(now_ns)
            if pos is None or _xy(pos, *self.pad) > PAD_M or core.speed() > core.p.arrive_speed:
                return self.late(now_ns, "not over the pad")
            self.transit = False
        c = core.call(self, "land", mav.MAV_CMD_NAV_LAND, (), now_ns)
        if c is None or c.result is None:
            return None
        if not c.ok:
            return Done("failed", c.why())
        self.phase = "descend"
        ap = core.ap
        if not ap.armed and ap.landed_state in (mav.MAV_LANDED_STATE_ON_GROUND,
                                                mav.MAV_LANDED_STATE_UNDEFINED):
            pos = core.position(now_ns)
            err = _xy(pos, *self.pad) if pos else None
            return Done("completed", error_m=err, flight_s=self.flown_s(now_ns))
        if ap.armed and ap.mode != Mode.LAND:
            return Done("failed", f"the autopilot left LAND for {ap.mode_name}")
        return self.late(now_ns, "not landed")


class LandOnCarTask(Task):
    """transit → wait → descend → meet → hold → climb (see schemas.aerial.LandOnCar)."""

    kind = "land_on_car"

    def start(self, core: AerialCore, now_ns: int) -> None:
        c = self.cmd
        assert isinstance(c, LandOnCar)
        core.want(c.car)
        pos = core.position(now_ns) or Vec3(c.x, c.y, c.approach_height)
        self.descent_s = (c.approach_height - c.contact_height) / core.p.descent_speed
        self.descend_at_ns = c.t_ns - int(self.descent_s * NS)
        transit_s = math.dist(pos, (c.x, c.y, c.approach_height)) / core.p.speed
        self.deadline_ns = max(c.t_ns, now_ns + int(transit_s * NS)) + int(
            (c.window_s + c.hold_s + 2 * self.descent_s + 10.0) * NS)
        self.arrived_ns = 0
        self.wait_s = 0.0
        self.ramp = (0, 0, 0.0)  # (start ns, end ns, start height)
        self.met_ns = 0
        self.error_m = 0.0
        self.met_flight_s = 0.0
        self.climb_from: Vec3 | None = None

    def tick(self, core: AerialCore, now_ns: int) -> Done | None:
        c = self.cmd
        assert isinstance(c, LandOnCar)
        st = _fly(self, core, now_ns)
        if st is not True:
            return st
        me = core.measured(now_ns)
        if me is None:
            return Done("failed", "no position of the drone")
        if self.phase == "climb":  # handed over: the car no longer matters
            top = self.climb_from or me
            self.send(core, SendSetpoint(top.x, top.y, c.approach_height), now_ns)
            if me.z >= c.approach_height - ARRIVE_M:
                return Done("completed", error_m=self.error_m, wait_s=self.wait_s,
                            flight_s=self.met_flight_s)
            return self.late(now_ns, "climbing back")
        car = core.tracks.get(c.car)
        car_fresh = car is not None and car.age_s(now_ns) <= core.p.body_timeout_s
        car_at = car.predict(now_ns) if car is not None and car_fresh else None
        if self.phase in ("start", "transit"):
            self.phase = "transit"
            self.send(core, SendSetpoint(c.x, c.y, c.approach_height), now_ns)
            there = (_xy(me, c.x, c.y) <= ARRIVE_M and abs(me.z - c.approach_height) <= ARRIVE_M
                     and core.speed() <= 0.1)
            if there:
                self.arrived_ns = now_ns
                self.phase = "wait"
            elif now_ns < self.descend_at_ns:
                return self.late(now_ns, "did not reach the rendezvous point")
        if self.phase == "wait":
            self.send(core, SendSetpoint(c.x, c.y, c.approach_height), now_ns)
            if now_ns < self.descend_at_ns:
                return None
        if self.phase in ("transit", "wait"):  # time to go down (late if still in transit)
            if car_at is None:
                return Done("failed", f"no pose of {c.car}: not descending blind")
            self.wait_s = max(0.0, (self.descend_at_ns - self.arrived_ns) / NS
                              ) if self.arrived_ns else 0.0
            down_s = max(0.0, me.z - c.contact_height) / core.p.descent_speed
            self.ramp = (now_ns, max(c.t_ns, now_ns + int(down_s * NS)), me.z)
            self.phase = "descend"
        if car_at is None:
            return Done("failed", f"lost {c.car}: no pose for "
                        f"{car.age_s(now_ns) if car else math.inf:.1f} s")
        assert car is not None
        near = _xy(car_at, me.x, me.y) <= c.capture_radius
        if self.phase == "descend":
            start, end, z0 = self.ramp
            k = 1.0 if end <= start else min(1.0, (now_ns - start) / (end - start))
            z = z0 + (c.contact_height - z0) * k
            vz = 0.0 if k >= 1.0 else (c.contact_height - z0) / ((end - start) / NS)
            if near:
                sp = SendSetpoint(car_at.x, car_at.y, z, car.vx, car.vy, vz, velocity=True)
            else:
                sp = SendSetpoint(c.x, c.y, z, 0.0, 0.0, vz, velocity=True)
            self.send(core, sp, now_ns, every_tick=True)
            if k >= 1.0 and me.z <= c.contact_height + 0.03:
                self.phase = "meet"
        if self.phase in ("meet", "hold"):  # with the car if it is near, else at the point
            sp = SendSetpoint(car_at.x, car_at.y, c.contact_height, car.vx, car.vy,
                              velocity=True) if near else SendSetpoint(c.x, c.y, c.contact_height)
            self.send(core, sp, now_ns, every_tick=True)
            err = _xy(car_at, me.x, me.y)
            if self.phase == "meet":
                if err <= c.tolerance:
                    self.met_ns, self.error_m = now_ns, err
                    self.met_flight_s = self.flown_s(now_ns)
                    self.phase = "hold"
                elif now_ns > c.t_ns + int(c.window_s * NS):
                    return Done("failed", f"missed {c.car}: {err:.2f} m apart at the end of "
                                f"the window", error_m=err, wait_s=self.wait_s)
                return None
            if now_ns - self.met_ns < int(c.hold_s * NS):
                return None
            self.phase = "climb"
            self.climb_from = me
            self.send(core, SendSetpoint(me.x, me.y, c.approach_height), now_ns)
        return self.late(now_ns, f"in phase {self.phase}")

    def end(self, core: AerialCore, outcome: Outcome, now_ns: int) -> None:
        c = self.cmd
        assert isinstance(c, LandOnCar)
        core.unwant(c.car)
        if outcome == "failed" and core.flying():  # never leave the drone down by the car
            pos = core.measured(now_ns)
            if pos is not None:
                core.setpoint(SendSetpoint(pos.x, pos.y, max(pos.z, c.approach_height)), now_ns)


class ReturnTask(Task):
    kind = "return"

    def start(self, core: AerialCore, now_ns: int) -> None:
        self.deadline_ns = now_ns + 120 * NS

    def tick(self, core: AerialCore, now_ns: int) -> Done | None:
        c = core.call(self, "return to launch", mav.MAV_CMD_NAV_RETURN_TO_LAUNCH, (), now_ns)
        if c is None or c.result is None:
            return None
        if not c.ok:
            return Done("failed", c.why())
        self.phase = "returning"
        ap = core.ap
        if not ap.armed and ap.landed_state in (mav.MAV_LANDED_STATE_ON_GROUND,
                                                mav.MAV_LANDED_STATE_UNDEFINED):
            return Done("completed", flight_s=self.flown_s(now_ns))
        if ap.armed and ap.mode != Mode.RTL:
            return Done("failed", f"the autopilot left RTL for {ap.mode_name}")
        return self.late(now_ns, "not home")


class HoldTask(Task):
    kind = "hold"

    def start(self, core: AerialCore, now_ns: int) -> None:
        self.here = core.position(now_ns)
        self.deadline_ns = now_ns + 10 * NS

    def tick(self, core: AerialCore, now_ns: int) -> Done | None:
        st = _fly(self, core, now_ns)
        if st is not True:
            return st
        if self.here is None:
            return Done("failed", "no position estimate")
        self.phase = "stopping"
        self.send(core, SendSetpoint(*self.here), now_ns)
        if core.speed() <= core.p.arrive_speed:
            pos = core.position(now_ns)
            err = math.dist(pos, self.here) if pos else None
            return Done("completed", error_m=err, flight_s=self.flown_s(now_ns))
        return self.late(now_ns, "still moving")


def _hold_here(core: AerialCore, now_ns: int) -> None:
    pos = core.position(now_ns)
    if pos is not None and core.flying() and core.ap.mode == Mode.GUIDED:
        core.setpoint(SendSetpoint(*pos), now_ns)


TASKS: dict[type, type[Task]] = {
    TakeOff: TakeOffTask, GoTo: GoToTask, Follow: FollowTask, Land: LandTask,
    LandOnCar: LandOnCarTask, Return: ReturnTask, Hold: HoldTask,
}


def make_task(cmd: DroneCommand, now_ns: int) -> Task:
    return TASKS[type(cmd)](cmd, now_ns)


def refusal(core: AerialCore, cmd: DroneCommand, now_ns: int) -> str:
    """Why `cmd` cannot be accepted now ("" if it can)."""
    p = core.p
    lo, hi = p.min_height, p.max_height
    flying = core.flying()
    if isinstance(cmd, TakeOff):
        if flying:
            return "already flying (use goto)"
        if not lo <= cmd.height <= hi:
            return f"height {cmd.height:g} m outside {lo:g}–{hi:g} m"
        return ""
    if isinstance(cmd, Return):
        return "" if core.ap.armed else "not armed: on the ground already"
    if not flying:
        return "not flying (take off first)"
    if isinstance(cmd, GoTo) and not lo <= cmd.z <= hi:
        return f"height {cmd.z:g} m outside {lo:g}–{hi:g} m (to go lower, land)"
    if isinstance(cmd, Follow) and cmd.body == p.body_name:
        return "cannot follow itself"
    if isinstance(cmd, LandOnCar):
        if cmd.t_ns <= now_ns:
            return "the rendezvous time has passed"
        if cmd.car == p.body_name:
            return "cannot land on itself"
        if not 0.02 <= cmd.contact_height <= cmd.approach_height - 0.05:
            return "contact height must be ≥ 0.02 m and 0.05 m below the approach height"
        if not lo <= cmd.approach_height <= hi:
            return f"approach height {cmd.approach_height:g} m outside {lo:g}–{hi:g} m"
    return ""
