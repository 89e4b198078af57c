"""The aerial agent's core: high-level drone commands → a sequence of autopilot requests.

Pure: MAVLink arrives already decoded as calls (`on_heartbeat`, `on_ack`, …), mocap poses and
commands as schema messages, time as Unix ns; what the core wants done comes out of `take()`
as actions (a COMMAND_LONG to send, a position target to send) and command results. The
shells (`aerial_mavlink.py`, `aerial_agent_cli.py`) do the encoding, the sockets and Zenoh.

One command runs at a time (a `Task`, in `aerial_tasks.py`); a new accepted command cancels
the running one, a refused one leaves it alone. Requests to the autopilot follow the MAVLink
command protocol: one COMMAND_LONG of a kind in flight, resent with a rising `confirmation`
when no COMMAND_ACK comes within `ack_timeout_s`, a refusal reported with the STATUSTEXT the
autopilot sent with it. The autopilot's heartbeat is watched: when it is older than
`link_timeout_s` the link counts as lost, the running command fails and new ones are refused;
what the drone does then is the autopilot's failsafe, not this core's business.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as mav

from drones import frames
from drones.modes import COPTER_MODES, Mode
from schemas.aerial import DroneCommand, DroneStatus, LandedState, Outcome
from schemas.header import Header
from schemas.vehicle import MocapPose

if TYPE_CHECKING:
    from drones.agent.tasks import Task

NS = 1_000_000_000
NO_ACK = -1  # Call.result when the autopilot never answered

LANDED: dict[int, LandedState] = {
    mav.MAV_LANDED_STATE_UNDEFINED: "unknown",
    mav.MAV_LANDED_STATE_ON_GROUND: "on_ground",
    mav.MAV_LANDED_STATE_IN_AIR: "in_air",
    mav.MAV_LANDED_STATE_TAKEOFF: "taking_off",
    mav.MAV_LANDED_STATE_LANDING: "landing",
}
RESULTS: dict[int, str] = {
    NO_ACK: "no answer",
    mav.MAV_RESULT_ACCEPTED: "accepted",
    mav.MAV_RESULT_TEMPORARILY_REJECTED: "temporarily rejected",
    mav.MAV_RESULT_DENIED: "denied",
    mav.MAV_RESULT_UNSUPPORTED: "unsupported",
    mav.MAV_RESULT_FAILED: "failed",
    mav.MAV_RESULT_IN_PROGRESS: "in progress",
}


@dataclass(frozen=True, slots=True)
class AgentParams:
    drone: str
    body: str = ""  # own mocap body (default drone<id>)
    link_timeout_s: float = 2.0  # [s] autopilot heartbeat older than this: link lost
    ack_timeout_s: float = 0.4  # [s] before a COMMAND_LONG is resent
    ack_attempts: int = 3
    text_window_s: float = 0.5  # [s] a STATUSTEXT this recent explains a refusal
    setpoint_period_s: float = 0.2  # [s] a held target is resent (PX4 OFFBOARD needs > 2 Hz)
    telemetry_hz: float = 50.0  # LOCAL_POSITION_NED and ATTITUDE asked for at this rate
    state_hz: float = 10.0  # EXTENDED_SYS_STATE
    battery_hz: float = 2.0  # SYS_STATUS
    min_height: float = 0.15  # [m] lowest go-to / follow height (lower: land)
    max_height: float = 2.5  # [m] the lab's ceiling, with a margin
    arrive_speed: float = 0.05  # [m/s] "still" once within tolerance
    speed: float = 1.0  # [m/s] the autopilot's cruise speed (for timeouts)
    climb_speed: float = 0.5  # [m/s]
    land_speed: float = 0.3  # [m/s]
    descent_speed: float = 0.3  # [m/s] land_on_car's descent onto the car
    body_timeout_s: float = 0.5  # [s] a tracked body's pose older than this is lost
    estimate_timeout_s: float = 0.5  # [s] LOCAL_POSITION_NED older than this is not used

    @property
    def body_name(self) -> str:
        return self.body or f"drone{self.drone}"


@dataclass(frozen=True, slots=True)
class SendCommand:
    """A COMMAND_LONG to the autopilot."""

    command: int
    params: tuple[float, ...]  # seven
    confirmation: int = 0


@dataclass(frozen=True, slots=True)
class SendSetpoint:
    """A SET_POSITION_TARGET_LOCAL_NED, here in the world frame (the shell maps it to NED)."""

    x: float
    y: float
    z: float
    vx: float = 0.0
    vy: float = 0.0
    vz: float = 0.0
    yaw: float | None = None
    velocity: bool = False  # send the velocity as feed-forward


Action = SendCommand | SendSetpoint


@dataclass(frozen=True, slots=True)
class Result:
    """One step of a command's fate, for the shell to publish as a CommandResult."""

    id: str
    command: str
    outcome: Outcome
    reason: str = ""
    command_stamp_ns: int = 0
    error_m: float | None = None
    wait_s: float | None = None
    flight_s: float | None = None


@dataclass(slots=True)
class Call:
    """One COMMAND_LONG under the command protocol; `result` None while unanswered."""

    command: int
    params: tuple[float, ...]
    label: str
    sent_ns: int
    attempts: int = 1
    result: int | None = None
    reason: str = ""

    @property
    def ok(self) -> bool:
        return self.result == mav.MAV_RESULT_ACCEPTED

    def why(self) -> str:
        """e.g. "the autopilot refused mode GUIDED (failed): … requires position"."""
        if self.result == NO_ACK:
            text = f"the autopilot did not answer {self.label}"
        else:
            result = RESULTS.get(self.result or 0, str(self.result))
            text = f"the autopilot refused {self.label} ({result})"
        return f"{text}: {self.reason}" if self.reason else text


@dataclass(slots=True)
class Caller:
    """Who asked for calls (a task, or the core's own background work), by label."""

    calls: dict[str, Call] = field(default_factory=dict)


@dataclass(slots=True)
class AutopilotView:
    """The autopilot as its telemetry describes it (world frame)."""

    heartbeat_ns: int = 0
    mode: int | None = None
    armed: bool = False
    system_status: int = 0
    landed_state: int = mav.MAV_LANDED_STATE_UNDEFINED
    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    vx: float = 0.0
    vy: float = 0.0
    vz: float = 0.0
    position_ns: int = 0
    yaw: float = 0.0
    attitude_ns: int = 0
    battery_v: float = 0.0
    battery_pct: int = -1
    text: str = ""
    text_ns: int = 0

    @property
    def mode_name(self) -> str:
        return "" if self.mode is None else COPTER_MODES.get(self.mode, f"MODE{self.mode}")


@dataclass(slots=True)
class BodyTrack:
    """A mocap body: its last pose and a velocity filtered from successive poses."""

    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    yaw: float = 0.0
    vx: float = 0.0
    vy: float = 0.0
    vz: float = 0.0
    capture_ns: int = 0
    poses: int = 0
    velocity_tau_s: float = 0.1  # [s] of the first-order filter on the velocity

    def update(self, pose: MocapPose) -> None:
        if pose.capture_ns <= self.capture_ns:
            return  # old or repeated
        if self.poses:
            dt = (pose.capture_ns - self.capture_ns) / NS
            if dt < 1.0:
                k = min(1.0, dt / self.velocity_tau_s)
                self.vx += k * ((pose.x - self.x) / dt - self.vx)
                self.vy += k * ((pose.y - self.y) / dt - self.vy)
                self.vz += k * ((pose.z - self.z) / dt - self.vz)
            else:
                self.vx = self.vy = self.vz = 0.0
        self.x, self.y, self.z = pose.x, pose.y, pose.z
        self.yaw = frames.quaternion_to_euler(pose.qx, pose.qy, pose.qz, pose.qw).yaw
        self.capture_ns = pose.capture_ns
        self.poses += 1

    def age_s(self, now_ns: int) -> float:
        return math.inf if not self.poses else (now_ns - self.capture_ns) / NS

    def predict(self, now_ns: int, horizon_s: float = 0.2) -> frames.Vec3:
        """Where the body is now, carried forward at its velocity (at most `horizon_s`)."""
        dt = max(0.0, min(horizon_s, (now_ns - self.capture_ns) / NS))
        return frames.Vec3(self.x + self.vx * dt, self.y + self.vy * dt, self.z + self.vz * dt)


class AerialCore:
    def __init__(self, params: AgentParams) -> None:
        self.p = params
        self.ap = AutopilotView()
        self.own = BodyTrack()
        self.tracks: dict[str, BodyTrack] = {}  # bodies a task follows
        self.task: Task | None = None
        self.pending: dict[int, Call] = {}  # by MAV_CMD: the one in flight
        self.link_ok = False
        self.link_losses = 0
        self.bad_commands = 0  # set by the shell (payloads that did not decode)
        self.refused = 0
        self.stray_acks = 0
        self._background = Caller()
        self._queue: list[tuple[str, int, tuple[float, ...]]] = []
        self._actions: list[Action] = []
        self._results: list[Result] = []
        self.last_setpoint: SendSetpoint | None = None
        self.last_setpoint_ns = 0

    # --- outputs -----------------------------------------------------------------------
    def take(self) -> tuple[list[Action], list[Result]]:
        """What to send and publish since the last call."""
        actions, results = self._actions, self._results
        self._actions, self._results = [], []
        return actions, results

    def setpoint(self, sp: SendSetpoint, now_ns: int) -> None:
        self._actions.append(sp)
        self.last_setpoint, self.last_setpoint_ns = sp, now_ns

    def call(self, caller: Caller, label: str, command: int, params: tuple[float, ...],
             now_ns: int) -> Call | None:
        """Ask the autopilot once per (caller, label); None until it could be sent."""
        known = caller.calls.get(label)
        if known is not None:
            return known
        busy = self.pending.get(command)
        if busy is not None and busy.result is None:
            return None  # one of this kind in flight: wait for its answer
        params = (tuple(params) + (0.0,) * 7)[:7]
        c = Call(command, params, label, now_ns)
        caller.calls[label] = c
        self.pending[command] = c
        self._actions.append(SendCommand(command, params, 0))
        return c

    # --- what the autopilot says -------------------------------------------------------
    def on_heartbeat(self, custom_mode: int, base_mode: int, system_status: int,
                     now_ns: int) -> None:
        ap = self.ap
        ap.heartbeat_ns = now_ns
        ap.mode = custom_mode
        ap.armed = bool(base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
        ap.system_status = system_status
        if not self.link_ok:
            self.link_ok = True
            self._request_streams()

    def on_local_position(self, n: float, e: float, d: float, vn: float, ve: float, vd: float,
                          now_ns: int) -> None:
        ap = self.ap
        ap.x, ap.y, ap.z = frames.ned_to_world(n, e, d)
        ap.vx, ap.vy, ap.vz = frames.ned_to_world(vn, ve, vd)
        ap.position_ns = now_ns

    def on_attitude(self, yaw_ned: float, now_ns: int) -> None:
        self.ap.yaw = frames.yaw_ned_to_world(yaw_ned)
        self.ap.attitude_ns = now_ns

    def on_extended_state(self, landed_state: int) -> None:
        self.ap.landed_state = landed_state

    def on_sys_status(self, voltage_mv: int, remaining_pct: int) -> None:
        self.ap.battery_v = voltage_mv / 1000 if voltage_mv != 0xFFFF else 0.0
        self.ap.battery_pct = remaining_pct if 0 <= remaining_pct <= 100 else -1

    def on_text(self, text: str, now_ns: int) -> None:
        self.ap.text, self.ap.text_ns = text, now_ns

    def on_ack(self, command: int, result: int, now_ns: int) -> None:
        c = self.pending.get(command)
        if c is None or c.result is not None:
            self.stray_acks += 1
            return
        if result == mav.MAV_RESULT_IN_PROGRESS:
            c.sent_ns = now_ns  # still working on it: wait longer
            return
        del self.pending[command]
        c.result = result
        if result != mav.MAV_RESULT_ACCEPTED:
            if now_ns - self.ap.text_ns <= self.p.text_window_s * NS:
                c.reason = self.ap.text
            self._run_task(now_ns)
            return
        ap = self.ap  # what the next heartbeat will say; known now
        if command == mav.MAV_CMD_DO_SET_MODE:
            ap.mode = int(c.params[1])
        elif command == mav.MAV_CMD_COMPONENT_ARM_DISARM:
            ap.armed = c.params[0] == 1.0
        elif command == mav.MAV_CMD_NAV_TAKEOFF:
            ap.landed_state = mav.MAV_LANDED_STATE_TAKEOFF
        elif command == mav.MAV_CMD_NAV_LAND:
            ap.mode = Mode.LAND
        elif command == mav.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            ap.mode = Mode.RTL
        self._run_task(now_ns)  # the next step of a sequence need not wait for a tick

    # --- mocap -------------------------------------------------------------------------
    def on_pose(self, pose: MocapPose) -> None:
        if pose.body == self.p.body_name:
            self.own.update(pose)
        elif pose.body in self.tracks:
            self.tracks[pose.body].update(pose)

    def wanted_bodies(self) -> set[str]:
        """Bodies the shell should subscribe to besides the drone's own."""
        return set(self.tracks)

    def want(self, body: str) -> BodyTrack:
        return self.tracks.setdefault(body, BodyTrack())

    def unwant(self, body: str) -> None:
        self.tracks.pop(body, None)

    # --- what tasks use ----------------------------------------------------------------
    def flying(self) -> bool:
        ap = self.ap
        if not ap.armed:
            return False
        if ap.landed_state == mav.MAV_LANDED_STATE_UNDEFINED:
            return ap.z > 0.1
        return ap.landed_state != mav.MAV_LANDED_STATE_ON_GROUND

    def position(self, now_ns: int) -> frames.Vec3 | None:
        """The drone's position: the autopilot's estimate, else its own mocap pose."""
        ap = self.ap
        if ap.position_ns and now_ns - ap.position_ns <= self.p.estimate_timeout_s * NS:
            return frames.Vec3(ap.x, ap.y, ap.z)
        if self.own.age_s(now_ns) <= self.p.estimate_timeout_s:
            return self.own.predict(now_ns)
        return None

    def measured(self, now_ns: int) -> frames.Vec3 | None:
        """The drone as mocap sees it (the frame a car is measured in), else the estimate."""
        if self.own.age_s(now_ns) <= self.p.body_timeout_s:
            return self.own.predict(now_ns)
        return self.position(now_ns)

    def speed(self) -> float:
        ap = self.ap
        return math.sqrt(ap.vx * ap.vx + ap.vy * ap.vy + ap.vz * ap.vz)

    # --- commands ----------------------------------------------------------------------
    def on_command(self, cmd: DroneCommand, now_ns: int) -> None:
        from drones.agent.tasks import make_task, refusal

        kind = cmd.__struct_config__.tag
        why = "no link to the autopilot" if not self.link_ok else refusal(self, cmd, now_ns)
        if why:
            self.refused += 1
            self._results.append(Result(cmd.id, str(kind), "refused", why, cmd.header.stamp_ns))
            return
        task = make_task(cmd, now_ns)
        if self.task is not None:
            self._end(self.task, "canceled", f"superseded by {cmd.id}", now_ns)
        self.task = task
        self._results.append(Result(cmd.id, task.kind, "accepted", "", cmd.header.stamp_ns))
        task.start(self, now_ns)
        self._run_task(now_ns)

    def _end(self, task: Task, outcome: Outcome, reason: str, now_ns: int,
             error_m: float | None = None, wait_s: float | None = None,
             flight_s: float | None = None) -> None:
        self.task = None if self.task is task else self.task
        task.end(self, outcome, now_ns)
        self._results.append(Result(task.cmd.id, task.kind, outcome, reason,
                                    task.cmd.header.stamp_ns, error_m, wait_s, flight_s))

    def _run_task(self, now_ns: int) -> None:
        task = self.task
        if task is None:
            return
        done = task.tick(self, now_ns)
        if done is not None:
            self._end(task, done.outcome, done.reason, now_ns, done.error_m, done.wait_s,
                      done.flight_s)

    # --- the loop ----------------------------------------------------------------------
    def step(self, now_ns: int) -> None:
        """Run periodically (≥ 20 Hz): link watch, resends, background requests, the task."""
        ap = self.ap
        if self.link_ok and now_ns - ap.heartbeat_ns > self.p.link_timeout_s * NS:
            self.link_ok = False
            self.link_losses += 1
            for c in self.pending.values():
                c.result, c.reason = NO_ACK, "link lost"
            self.pending.clear()
            self._queue.clear()
            if self.task is not None:
                self._end(self.task, "failed", "link to the autopilot lost", now_ns)
        for command, c in list(self.pending.items()):
            if now_ns - c.sent_ns <= self.p.ack_timeout_s * NS:
                continue
            if c.attempts < self.p.ack_attempts:
                self._actions.append(SendCommand(command, c.params, c.attempts))
                c.attempts += 1
                c.sent_ns = now_ns
            else:
                del self.pending[command]
                c.result, c.reason = NO_ACK, f"no COMMAND_ACK after {c.attempts} attempts"
        if self._queue:
            label, command, params = self._queue[0]
            if self.call(self._background, label, command, params, now_ns) is not None:
                self._queue.pop(0)
        self._run_task(now_ns)

    def _request_streams(self) -> None:
        """Ask for the telemetry this agent lives on (after every link (re)gain)."""
        self._background = Caller()
        rates = ((mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED, self.p.telemetry_hz),
                 (mav.MAVLINK_MSG_ID_ATTITUDE, self.p.telemetry_hz),
                 (mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, self.p.state_hz),
                 (mav.MAVLINK_MSG_ID_SYS_STATUS, self.p.battery_hz))
        self._queue = [(f"stream {msg_id}", mav.MAV_CMD_SET_MESSAGE_INTERVAL,
                        (float(msg_id), 1e6 / hz)) for msg_id, hz in rates]

    # --- status ------------------------------------------------------------------------
    def status(self, header: Header, now_ns: int, counters: dict[str, int]) -> DroneStatus:
        ap = self.ap
        pos = self.position(now_ns) or frames.Vec3(ap.x, ap.y, ap.z)
        task = self.task
        age = (now_ns - ap.heartbeat_ns) / 1e6 if ap.heartbeat_ns else 1e9
        return DroneStatus(
            header, self.p.drone, self.link_ok, max(0.0, age), ap.mode_name, ap.armed,
            LANDED.get(ap.landed_state, "unknown"), pos.x, pos.y, pos.z, ap.yaw,
            ap.vx, ap.vy, ap.vz, ap.battery_v, ap.battery_pct,
            task.cmd.id if task else "", task.kind if task else "", task.phase if task else "",
            ap.text, counters.get("rx", 0), counters.get("tx", 0), counters.get("bad", 0),
            self.bad_commands, counters.get("vision", 0))

