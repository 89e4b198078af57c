"""The onboard agent's decisions: mode, watchdogs, and what to command. Pure: the process shell
feeds it what arrives (poses, references, manual commands, e-stop, CAN status) with their
receive times and asks `step(now)` for a drive command.

Watchdogs, checked every step (times in Unix ns, wall clock):
- pose older than `pose_timeout` (from its capture time) → brake to a stop; a pose captured
  more than `pose_timeout` in the future is dropped (and counted in `rejected`);
- reference past its `valid_until` → stop along the path;
- no motor-controller status for `can_timeout` → fault, brake;
- e-stop engaged → brake at once (latched until released);
- manual mode without a fresh command for `manual_timeout`, or the deadman released → brake;
- automated, a body in the lane ahead nearer than the car can stop in (`aeb`) → brake.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import can

from mainframe.roadmap import Path, Projection, RoadMap
from minicity.geometry import quaternion_yaw
from schemas import canframes as cf
from schemas.vehicle import (
    BodyState,
    FollowRef,
    ManualCommand,
    MocapPose,
    MocapScene,
    Mode,
    Reference,
    SpeedRef,
    StopRef,
    TrajectoryRef,
    V2VState,
)
from vehicle_agent import aeb, cacc, tracking
from vehicle_agent.aeb import AebParams
from vehicle_agent.car import LAB_CAR, CarParams
from vehicle_agent.drive_model import DriveModel

MS = 1_000_000  # ns
TRAVEL_MIN_SPEED = 0.05  # [m/s] slower, a step's travel is mostly the mocap's noise
# [m] a step's travel this far off the wheels' is a jump (a pose after a gap, a mocap
# restart), not the scale: left out of its measurement
TRAVEL_JUMP_M = 0.02
V2V_FRESH_NS = 300 * MS  # a leader's V2V state older than this is not fed forward (ACC)


@dataclass(frozen=True, slots=True)
class AgentParams:
    car: CarParams = LAB_CAR
    gains: tracking.Gains = tracking.Gains()
    pose_timeout_ns: int = 100 * MS
    can_timeout_ns: int = 200 * MS
    manual_timeout_ns: int = 200 * MS
    stop_decel: float = 0.4  # [m/s²] controlled stop along the path
    brake_current: float = 10.0  # [A] braking to a stop (pose lost, deadman, fault)
    estop_current: float = 20.0  # [A]
    manual_max_speed: float = 0.5  # [m/s]
    manual_max_steer: float = 0.40  # [rad]
    max_speed: float = 0.8  # [m/s] automation's own cap
    station: str | None = None  # the driver station allowed to drive this car


@dataclass(frozen=True, slots=True)
class DriveCommand:
    """What the shell turns into CAN frames: a motor set-point and a steering angle."""

    kind: Literal["rpm", "brake"]
    value: float  # ERPM, or brake current [A]
    steer: float  # [rad]
    servo_enable: bool = True


@dataclass(slots=True)
class Tracking:
    """Where the car is on its path and how far off its reference."""

    path: str = ""
    s: float = 0.0
    v: float = 0.0
    lateral_error: float = 0.0
    longitudinal_error: float = 0.0


@dataclass(slots=True)
class AgentCore:
    map: RoadMap
    car_id: str
    params: AgentParams = field(default_factory=AgentParams)
    pose: MocapPose | None = None
    reference: Reference | None = None
    manual: ManualCommand | None = None
    manual_rx_ns: int = 0
    manual_mode: bool = False
    estop: bool = False
    estop_reason: str = ""
    wheel_speed: float = 0.0  # [m/s] from the motor controller's status (nominal wheel)
    drive: DriveModel = field(default_factory=DriveModel)  # the scale and lag, as measured
    status_rx_ns: int = 0
    mode: Mode = "idle"
    faults: list[str] = field(default_factory=list)
    track: Tracking = field(default_factory=Tracking)
    rejected: int = 0  # inputs refused (wrong car, unknown path, foreign station, future pose)
    mainframe_seen: bool = False
    mainframe_lost: bool = False
    scene: list[BodyState] = field(default_factory=list)  # every body, for the AEB
    aeb_params: AebParams = field(default_factory=AebParams)
    aeb_brakes: int = 0  # control periods the AEB braked
    _proj: Projection | None = None
    _stop_speed: float | None = None  # [m/s] ramp of a controlled stop
    _last_step_ns: int = 0
    _estop_stamp_ns: int = 0
    v2v: dict[str, V2VState] = field(default_factory=dict)  # the newest state of each car
    accel_cmd: float = 0.0  # [m/s²] what it commands now: its own V2V state's `a`
    _follow_v: float | None = None  # [m/s] a platoon member's speed set-point, integrated

    # --- inputs ---------------------------------------------------------------------
    def on_pose(self, pose: MocapPose) -> None:
        if pose.tracked and (self.pose is None or pose.capture_ns >= self.pose.capture_ns):
            self.pose = pose

    def on_reference(self, ref: Reference) -> None:
        """Take a reference, unless it is for an unknown path or older than the one in hand
        from the same sender (replayed, or overtaken on the link): those are counted."""
        cur = self.reference
        if ref.path not in self.map.paths or (
                cur is not None and cur.header.source == ref.header.source
                and ref.header.stamp_ns < cur.header.stamp_ns):
            self.rejected += 1
            return
        if self.track.path and ref.path != self.track.path:
            self._proj = None  # a new path: match without a hint once
        self.reference = ref

    def on_manual(self, cmd: ManualCommand, now_ns: int) -> bool:
        """Take a driver station's command; False (and counted) if that station may not."""
        if cmd.car != self.car_id or self.params.station is None or (
                cmd.station != self.params.station):
            self.rejected += 1
            return False
        self.manual, self.manual_rx_ns = cmd, now_ns
        if cmd.request == "manual":
            self.manual_mode = True
        elif cmd.request == "auto":
            self.manual_mode = False
            self.reference = None  # automation resumes with a fresh reference only
        return True

    def on_mainframe(self, alive: bool) -> None:
        """The mainframe's liveliness token came or went (killed: at once; hung: after its
        lease). Once seen and then gone, automation brakes to a stop: the references in hand
        were planned by a coordinator that no longer answers for them."""
        if alive:
            self.mainframe_seen, self.mainframe_lost = True, False
        elif self.mainframe_seen:
            self.mainframe_lost = True

    def on_scene(self, scene: MocapScene) -> None:
        self.scene = scene.bodies

    def on_v2v(self, state: V2VState) -> None:
        """Another car's V2V state; an older one than in hand (reordered) is counted."""
        if state.car == self.car_id:
            return
        cur = self.v2v.get(state.car)
        if cur is not None and state.header.stamp_ns < cur.header.stamp_ns:
            self.rejected += 1
            return
        self.v2v[state.car] = state

    def own_v2v(self) -> tuple[str, float, float, float]:
        """(path, s, v, a) for its own V2V state."""
        t = self.track
        return t.path, t.s, self.speed, self.accel_cmd if self.mode == "auto" else 0.0

    def on_estop(self, engaged: bool, reason: str, stamp_ns: int = 0) -> None:
        """Engage or release; a message created before the last one applied (from anyone) is
        stale — an old release must never undo a newer e-stop — and is counted."""
        if stamp_ns and stamp_ns < self._estop_stamp_ns:
            self.rejected += 1
            return
        self._estop_stamp_ns = max(self._estop_stamp_ns, stamp_ns)
        self.estop, self.estop_reason = engaged, reason

    def on_status(self, erpm: float, now_ns: int) -> None:
        self.wheel_speed = self.params.car.speed(erpm)
        self.status_rx_ns = now_ns
        self.drive.on_status(now_ns, self.wheel_speed)

    @property
    def speed(self) -> float:
        """[m/s] over the ground: the wheels' speed at the measured scale."""
        return self.drive.scale * self.wheel_speed

    # --- the step -------------------------------------------------------------------
    def step(self, now_ns: int) -> DriveCommand:
        cmd = self._step(now_ns)
        self.drive.on_command(now_ns, self.params.car.speed(cmd.value) if cmd.kind == "rpm"
                              else None)
        return cmd

    def _step(self, now_ns: int) -> DriveCommand:
        p = self.params
        dt = min(0.1, (now_ns - self._last_step_ns) / 1e9) if self._last_step_ns else 0.02
        self._last_step_ns = now_ns
        faults: list[str] = []
        if self.pose is not None and self.pose.capture_ns - now_ns > p.pose_timeout_ns:
            # Captured further in the future than a pose may be old: a forged stamp or a broken
            # clock. Kept, it would never turn stale and would shadow every real pose after it.
            self.pose = None
            self.rejected += 1
            faults.append("pose_future")
        self.track.v = self.speed
        pose_ok = self.pose is not None and now_ns - self.pose.capture_ns <= p.pose_timeout_ns
        if self.pose is not None and not pose_ok:
            faults.append("pose_stale")
        can_ok = self.status_rx_ns and now_ns - self.status_rx_ns <= p.can_timeout_ns
        if not can_ok:
            faults.append("can_status_stale")
        steer = self._steer_along_path(now_ns, dt) if pose_ok else 0.0
        self.faults = faults
        if self.estop:
            self.mode = "estop"
            return self._brake(p.estop_current, steer)
        if not can_ok:
            self.mode = "fault"
            return self._brake(p.brake_current, steer)
        if self.manual_mode:
            return self._manual(now_ns)
        if self.mainframe_lost:  # every car at once: stop as hard as an e-stop, in the lane
            faults.append("mainframe_lost")
            self.mode = "stopping" if self.reference is not None else "idle"
            return self._brake(p.estop_current, steer)
        if not pose_ok:
            self.mode = "stopping" if self.reference is not None else "idle"
            return self._brake(p.brake_current, 0.0)
        ref = self.reference
        if ref is None or now_ns < ref.valid_from_ns:
            self.mode = "idle"
            return self._brake(p.brake_current / 2, steer)
        if isinstance(ref, StopRef) or now_ns > ref.valid_until_ns:
            if not isinstance(ref, StopRef):
                faults.append("reference_stale")
            self.mode = "stopping"
            stop_s = ref.stop_s if isinstance(ref, StopRef) else None
            return self._controlled_stop(stop_s, steer, dt)
        # the scene scanned once a tick: the AEB, and the CACC law (which needs the whole gap)
        ahead = self._ahead(now_ns, math.inf if isinstance(ref, FollowRef)
                            else aeb.reach(self.speed, self.aeb_params))
        if ahead[0] != math.inf and aeb.must_brake(self.speed, *ahead, self.aeb_params):
            faults.append("aeb")
            self.mode = "stopping"
            self.aeb_brakes += 1
            return self._brake(p.brake_current, steer)
        self._stop_speed = None
        self.mode = "auto"
        tau = p.gains.motor_tau if self.drive.tau is None else self.drive.tau
        if not isinstance(ref, FollowRef):
            self._follow_v = None
        if isinstance(ref, TrajectoryRef):
            s_ref, v_ref, u_ref = tracking.trajectory_setpoint(ref, now_ns)
            path = self.map.paths[ref.path]
            err = path.delta(self.track.s, path.wrap(s_ref))
            self.track.longitudinal_error = err
            v_cmd = tracking.speed(v_ref, u_ref, err, p.gains, self.drive.tau)
            self.accel_cmd = u_ref
        elif isinstance(ref, FollowRef):
            self.track.longitudinal_error = 0.0
            v_cmd = self._follow(ref, ahead, now_ns, dt, tau)
        else:
            assert isinstance(ref, SpeedRef)
            self.track.longitudinal_error = 0.0
            v_cmd = max(0.0, ref.speed + tau * ref.accel)
            self.accel_cmd = ref.accel
        return self._drive(min(v_cmd, p.max_speed), steer)

    def _follow(self, ref: FollowRef, ahead: tuple[float, float], now_ns: int, dt: float,
                tau: float) -> float:
        """A platoon member's speed set-point: the CACC law on the gap the scene shows
        (`ahead`) and the leader's V2V state (its speed and commanded acceleration, if
        fresh)."""
        gap, v_lead = ahead
        lead = self.v2v.get(ref.leader)
        a_lead = None
        if lead is not None and now_ns - lead.header.stamp_ns <= V2V_FRESH_NS:
            a_lead, v_lead = lead.a, lead.v  # the leader's own speed: cleaner than mocap's
        a = cacc.acceleration(gap, self.speed, v_lead, a_lead, ref.headway_s,
                              ref.standstill_m, ref.speed)
        v = self._follow_v
        if v is None or abs(v - self.speed) > 0.1:  # re-synced after a stop, a plan
            v = self.speed
        self._follow_v = v = min(max(0.0, v + a * dt), ref.speed)
        self.accel_cmd = a
        return max(0.0, v + tau * a)

    # --- helpers --------------------------------------------------------------------
    def _ahead(self, now_ns: int, within: float) -> tuple[float, float]:
        """(body gap [m], its speed along the lane) of the nearest body in the lane ahead
        within the AEB's look-ahead and nearer than `within`, from the mocap scene; (inf, 0)
        if none."""
        pose = self.pose
        if not self.scene or not self.track.path or pose is None:
            return math.inf, 0.0
        yaw = quaternion_yaw(pose.qx, pose.qy, pose.qz, pose.qw)
        me = BodyState(f"car{self.car_id}", pose.capture_ns, pose.x, pose.y, yaw)
        return aeb.obstacle_ahead(self.map.paths[self.track.path], self.track.s, me,
                                  self.scene, now_ns, self.aeb_params, within)

    def _steer_along_path(self, now_ns: int, dt: float) -> float:
        """Match the pose to the reference's path and compute the steering angle.

        The pose is carried forward over its age (capture to now) at the car's speed, so that
        mocap latency and link delay do not turn into a tracking lag of v × age. The step's
        travel along the path, against the wheels', measures the drive's speed scale.
        """
        assert self.pose is not None
        path_id = self.reference.path if self.reference is not None else self.track.path
        if not path_id:
            return 0.0
        path: Path = self.map.paths[path_id]
        pose = self.pose
        yaw = quaternion_yaw(pose.qx, pose.qy, pose.qz, pose.qw)
        ahead = self.speed * max(0.0, (now_ns - pose.capture_ns) / 1e9)
        x, y = pose.x + ahead * math.cos(yaw), pose.y + ahead * math.sin(yaw)
        hint = self._proj.s if self._proj is not None and self.track.path == path_id else None
        proj = path.project(x, y, yaw, hint=hint)
        if hint is not None and self.wheel_speed > TRAVEL_MIN_SPEED:
            wheel_m, seen_m = self.wheel_speed * dt, path.delta(hint, proj.s)
            if abs(seen_m - self.drive.scale * wheel_m) <= TRAVEL_JUMP_M:
                self.drive.on_travel(wheel_m, seen_m)
        self._proj = proj
        t = self.track
        t.path, t.s, t.lateral_error = path_id, proj.s, proj.offset
        return tracking.steer(path, proj, self.speed, self.params.gains, self.params.car)

    def _drive(self, v_cmd: float, steer: float) -> DriveCommand:
        """A speed over the ground, as the wheels' set-point at the measured scale."""
        return DriveCommand("rpm", self.params.car.erpm(v_cmd / self.drive.scale), steer)

    def _brake(self, current: float, steer: float) -> DriveCommand:
        self._stop_speed = None
        return DriveCommand("brake", current, steer)

    def _controlled_stop(self, stop_s: float | None, steer: float, dt: float) -> DriveCommand:
        """Ramp the speed down at `stop_decel` along the path, or stop at `stop_s`."""
        p = self.params
        v = self._stop_speed if self._stop_speed is not None else self.speed
        v = max(0.0, v - p.stop_decel * dt)
        if stop_s is not None and self.track.path:
            path = self.map.paths[self.track.path]
            remaining = path.delta(self.track.s, path.wrap(stop_s))
            v = min(v, math.sqrt(max(0.0, 2.0 * p.stop_decel * remaining)))
        if v <= 0.02:
            return self._brake(p.brake_current, steer)
        self._stop_speed = v
        return self._drive(v, steer)

    def _manual(self, now_ns: int) -> DriveCommand:
        p = self.params
        cmd = self.manual
        fresh = cmd is not None and now_ns - self.manual_rx_ns <= p.manual_timeout_ns
        self.mode = "manual"
        if not fresh or cmd is None:
            self.faults.append("manual_stale")
            return self._brake(p.brake_current, 0.0)
        steer = max(-p.manual_max_steer, min(p.manual_max_steer, cmd.steer))
        if not cmd.deadman:
            return self._brake(p.brake_current, steer)
        speed = max(-p.manual_max_speed, min(p.manual_max_speed, cmd.speed))
        return DriveCommand("rpm", p.car.erpm(speed), steer)


def command_frames(cmd: DriveCommand, vesc_id: int, counter: int) -> list[can.Message]:
    """The CAN frames that carry a drive command: motor set-point, then servo angle."""
    if cmd.kind == "rpm":
        motor = cf.vesc_frame("VESC_SET_RPM", vesc_id, ERPM=round(cmd.value))
    else:
        motor = cf.vesc_frame("VESC_SET_CURRENT_BRAKE", vesc_id, Current=cmd.value)
    servo = cf.servo_frame("SERVO_CMD", Angle=round(math.degrees(cmd.steer), 2),
                           Enable=int(cmd.servo_enable), Counter=counter % 16)
    return [motor, servo]


STATUS_ID = (cf.STATUS << 8)  # the one frame the core uses, before its node id


def take_frame(core: AgentCore, msg: can.Message, vesc_id: int, now_ns: int) -> bool:
    """Feed a received frame to the core; False if it was not a frame of ours. Only the
    motor controller's STATUS is decoded (the other status frames are for the log)."""
    if msg.is_extended_id and msg.arbitration_id == STATUS_ID | vesc_id or not (
            msg.is_extended_id and msg.arbitration_id >> 8 in cf.VESC_STATUS_COMMANDS):
        return _take(core, msg, vesc_id, now_ns)
    return True


def _take(core: AgentCore, msg: can.Message, vesc_id: int, now_ns: int) -> bool:
    try:
        frame = cf.decode(msg)
    except cf.FrameError:
        return False
    if frame.name == "VESC_STATUS" and frame.node == vesc_id:
        core.on_status(frame.signals["ERPM"], now_ns)
    return True

