"""An ArduPilot-Copter-like autopilot as a pure core: modes, arming, commands, failsafes.

What a ground station or companion computer sees of ArduCopter 4.x, reduced to what the lab
uses: the GUIDED, LAND and RTL modes (and STABILIZE, the boot mode, on the ground), arming
and disarming with ArduPilot's pre-arm checks, NAV_TAKEOFF / NAV_LAND / RETURN_TO_LAUNCH,
SET_MESSAGE_INTERVAL (`drone_streams`), position and velocity targets in the local NED frame
(a position target with a velocity moves with it, as ArduCopter's do, until renewed), and the
failsafes: GCS heartbeat lost (FS_GCS_TIMEOUT → LAND), position estimate lost in flight (EKF
failsafe → LAND), low / critical battery (→ RTL / LAND). It refuses what ArduPilot refuses,
with its result code and a STATUSTEXT-like reason: takeoff while disarmed, not in GUIDED or
already flying → FAILED; arming without a position estimate or in a mode that cannot arm →
FAILED; bad parameters → DENIED. It disarms on touchdown in LAND and RTL, and after
`disarm_delay_s` on the ground in any other mode.

The position estimate stands for the EKF fed by VISION_POSITION_ESTIMATE: the body's true
position (an ideal filter) while vision messages keep arriving and agree with it within a
gate, otherwise none. Everything is in NED (the frames module maps the body's world state),
time comes in as Unix ns, and the body is a `drone_dynamics.Drone` stepped by `step`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from pymavlink.dialects.v20 import ardupilotmega as mav

from drones import frames
from drones.emulator.dynamics import Drone
from drones.emulator.streams import Streams
from drones.modes import COPTER_MODES, Mode

NS = 1_000_000_000
FORCE_MAGIC = 21196.0  # param2 of COMPONENT_ARM_DISARM that skips the checks (ArduPilot)


@dataclass(frozen=True, slots=True)
class AutopilotParams:
    gcs_sysid: int = 255  # SYSID_MYGCS: whose heartbeats hold the GCS failsafe off
    link_timeout_s: float = 5.0  # FS_GCS_TIMEOUT [s]
    link_action: Literal["land", "rtl"] = "land"  # FS_GCS_ENABLE's action
    position_source: Literal["vision", "internal"] = "vision"  # internal: always estimated
    vision_timeout_s: float = 0.5  # [s] without vision the estimate is lost
    vision_gate_m: float = 0.3  # [m] a vision position further from the body is rejected
    vision_gate_rad: float = 0.5  # [rad] same for its yaw
    vision_max_age_s: float = 0.5  # [s] older vision samples are rejected
    ekf_failsafe_s: float = 1.0  # [s] in flight without an estimate → LAND
    disarm_delay_s: float = 10.0  # DISARM_DELAY [s] on the ground, outside LAND/RTL
    land_detect_s: float = 1.0  # [s] on the floor and still before "landed"
    speed_xy: float = 1.0  # WPNAV_SPEED [m/s] (lab scale)
    speed_up: float = 0.5  # WPNAV_SPEED_UP [m/s]
    speed_down: float = 0.4  # WPNAV_SPEED_DN [m/s]
    land_speed: float = 0.3  # LAND_SPEED [m/s]
    accel_xy: float = 1.5  # [m/s²] of the position controller's sqrt profile
    accel_z: float = 1.0  # [m/s²]
    pos_gain: float = 1.5  # PSC_POSXY_P [1/s] (≤ 1/(4·velocity lag) keeps it from overshooting)
    takeoff_done_m: float = 0.05  # [m] within this of the takeoff height: takeoff complete
    rtl_alt: float = 1.0  # RTL_ALT [m]
    ceiling: float = 3.0  # FENCE_ALT_MAX [m]: takeoffs and targets above it are refused
    battery_arm_pct: int = 30  # BATT_ARM: no arming below
    battery_low_pct: int = 20  # → RTL
    battery_critical_pct: int = 10  # → LAND
    velocity_timeout_s: float = 3.0  # [s] a velocity target not renewed → stop


@dataclass(slots=True)
class Target:
    """What GUIDED flies to: a position (NED) with velocity feed-forward, or a velocity."""

    n: float
    e: float
    d: float
    vn: float = 0.0
    ve: float = 0.0
    vd: float = 0.0
    yaw: float | None = None  # NED yaw
    velocity_only: bool = False
    stamp_ns: int = 0


Reply = tuple[int, str]  # (MAV_RESULT, reason for the STATUSTEXT; "" none)


def sqrt_controller(error: float, gain: float, accel: float) -> float:
    """ArduPilot's position-to-speed law: linear near the target, √(2·a·e) further out, so
    the vehicle can always brake within its acceleration limit."""
    e = abs(error)
    linear = accel / (gain * gain)
    speed = gain * e if e <= linear else math.sqrt(2.0 * accel * (e - 0.5 * linear))
    return math.copysign(speed, error)


class Autopilot:
    """The flight software of one emulated drone. Every input is a method taking `now_ns`;
    `step` runs the control loop, the failsafes and the land detector."""

    def __init__(self, params: AutopilotParams, drone: Drone, sysid: int) -> None:
        self.p = params
        self.drone = drone
        self.sysid = sysid
        self.mode = Mode.STABILIZE
        self.armed = False
        self.landed = True  # ArduPilot's land_complete
        self.taking_off = False
        self.takeoff_d = 0.0  # [m] NED down of the takeoff height
        self.target: Target | None = None
        self.home: frames.Vec3 | None = None  # NED, set on arming
        self.rtl_phase = ""  # climb, return, land
        self.rtl_d = 0.0  # [m] NED down of the return height
        self.land_hold: tuple[float, float] | None = None  # (n, e) held while landing
        self.streams = Streams()
        self.texts: list[tuple[int, str]] = []  # (MAV_SEVERITY, text) for STATUSTEXT
        self.failsafe: set[str] = set()  # gcs, ekf, battery_low, battery_critical
        self.last_gcs_ns = 0  # last heartbeat from the GCS (0: never)
        self.last_vision_ns = 0  # last vision sample accepted
        self.vision_ok_since_ns = 0
        self.no_position_since_ns = 0
        self.landed_since_ns = 0
        self.still_since_ns = 0  # on the floor and still (for the land detector)
        self.counters: dict[str, int] = {}
        self.boot_ns = 0

    # --- what the autopilot knows ------------------------------------------------------
    def truth_ned(self) -> frames.Vec3:
        d = self.drone
        return frames.world_to_ned(d.x, d.y, d.z)

    def velocity_ned(self) -> frames.Vec3:
        d = self.drone
        return frames.world_to_ned(d.vx, d.vy, d.vz)

    def attitude_ned(self) -> frames.Euler:
        d = self.drone
        return frames.attitude_world_to_ned(frames.Euler(d.roll, d.pitch, d.yaw))

    def position_ok(self, now_ns: int) -> bool:
        """The EKF has a position: internal source, or vision fresh within its timeout."""
        if self.p.position_source == "internal":
            return True
        age = now_ns - self.last_vision_ns
        return self.last_vision_ns > 0 and age <= self.p.vision_timeout_s * NS

    def battery_pct(self) -> int:
        return round(100 * self.drone.charge)

    def landed_state(self) -> int:
        """MAV_LANDED_STATE for EXTENDED_SYS_STATE."""
        if self.landed:
            return mav.MAV_LANDED_STATE_ON_GROUND
        if self.taking_off:
            return mav.MAV_LANDED_STATE_TAKEOFF
        if self.mode == Mode.LAND or (self.mode == Mode.RTL and self.rtl_phase == "land"):
            return mav.MAV_LANDED_STATE_LANDING
        return mav.MAV_LANDED_STATE_IN_AIR

    def system_status(self) -> int:
        if self.failsafe:
            return mav.MAV_STATE_CRITICAL
        return mav.MAV_STATE_ACTIVE if self.armed else mav.MAV_STATE_STANDBY

    def base_mode(self) -> int:
        flags = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mav.MAV_MODE_FLAG_STABILIZE_ENABLED
        if self.mode in (Mode.GUIDED, Mode.RTL, Mode.LAND):
            flags |= mav.MAV_MODE_FLAG_GUIDED_ENABLED
        if self.armed:
            flags |= mav.MAV_MODE_FLAG_SAFETY_ARMED
        return flags

    def _count(self, what: str) -> None:
        self.counters[what] = self.counters.get(what, 0) + 1

    def _say(self, text: str, severity: int = mav.MAV_SEVERITY_WARNING) -> None:
        self.texts.append((severity, text[:50]))  # STATUSTEXT holds 50 characters

    # --- inputs ------------------------------------------------------------------------
    def on_heartbeat(self, sysid: int, mav_type: int, now_ns: int) -> None:
        if sysid == self.p.gcs_sysid and mav_type == mav.MAV_TYPE_GCS:
            self.last_gcs_ns = now_ns
            if "gcs" in self.failsafe:
                self.failsafe.discard("gcs")
                self._say("GCS failsafe cleared", mav.MAV_SEVERITY_INFO)

    def on_vision(self, n: float, e: float, d: float, yaw: float, stamp_ns: int,
                  now_ns: int) -> bool:
        """A VISION_POSITION_ESTIMATE (NED, yaw CW from north); False if rejected."""
        if not all(math.isfinite(v) for v in (n, e, d, yaw)):
            self._count("vision_invalid")
            return False
        age = now_ns - stamp_ns
        if age > self.p.vision_max_age_s * NS or age < -0.1 * NS:
            self._count("vision_stale")
            return False
        t = self.truth_ned()
        # the body moved on since the camera saw it: compare with where it was then
        lag = max(0.0, age / NS)
        v = self.velocity_ned()
        dist = math.dist((n, e, d), (t.x - v.x * lag, t.y - v.y * lag, t.z - v.z * lag))
        yaw_err = abs(frames.wrap(yaw - self.attitude_ned().yaw))
        if dist > self.p.vision_gate_m or yaw_err > self.p.vision_gate_rad:
            self._count("vision_rejected")
            return False
        if not self.position_ok(now_ns):
            self.vision_ok_since_ns = now_ns
        self.last_vision_ns = now_ns
        return True

    def command(self, command: int, params: tuple[float, ...], now_ns: int,
                confirmation: int = 0) -> Reply:
        """A COMMAND_LONG → (MAV_RESULT, reason)."""
        p1, p2, _, _, _, _, p7 = (tuple(params) + (0.0,) * 7)[:7]
        if command == mav.MAV_CMD_DO_SET_MODE:
            if not math.isfinite(p1) or not int(p1) & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                return mav.MAV_RESULT_DENIED, "Mode change: custom mode flag not set"
            if not math.isfinite(p2):
                return mav.MAV_RESULT_DENIED, "Mode change: invalid mode"
            return self.set_mode(int(p2), now_ns)
        if command == mav.MAV_CMD_COMPONENT_ARM_DISARM:
            force = p2 == FORCE_MAGIC
            if p1 == 1.0:
                return self.arm(now_ns, force)
            if p1 == 0.0:
                return self.disarm(now_ns, force)
            return mav.MAV_RESULT_DENIED, "Arm: param1 must be 0 or 1"
        if command == mav.MAV_CMD_NAV_TAKEOFF:
            return self.takeoff(p7, now_ns, confirmation)
        if command == mav.MAV_CMD_NAV_LAND:
            return self.set_mode(Mode.LAND, now_ns)
        if command == mav.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return self.set_mode(Mode.RTL, now_ns)
        if command == mav.MAV_CMD_SET_MESSAGE_INTERVAL:
            if not math.isfinite(p1):
                return mav.MAV_RESULT_DENIED, ""
            return self.streams.set_interval(int(p1), p2, now_ns), ""
        if command == mav.MAV_CMD_REQUEST_MESSAGE:
            if not math.isfinite(p1):
                return mav.MAV_RESULT_DENIED, ""
            return self.streams.request(int(p1)), ""
        self._count("unsupported_command")
        return mav.MAV_RESULT_UNSUPPORTED, ""

    def set_mode(self, mode: int, now_ns: int) -> Reply:
        if mode not in COPTER_MODES:
            return mav.MAV_RESULT_DENIED, f"Mode change failed: no mode {mode}"
        name = COPTER_MODES[mode]
        if mode not in Mode._value2member_map_:
            return mav.MAV_RESULT_FAILED, f"Mode change to {name} failed: not emulated"
        new = Mode(mode)
        if new == self.mode:
            return mav.MAV_RESULT_ACCEPTED, ""
        if new in (Mode.GUIDED, Mode.RTL) and not self.position_ok(now_ns):
            return mav.MAV_RESULT_FAILED, f"Mode change to {name} failed: requires position"
        if new == Mode.RTL and self.home is None:
            return mav.MAV_RESULT_FAILED, "Mode change to RTL failed: no home"
        if new == Mode.STABILIZE and not self.landed:
            return mav.MAV_RESULT_FAILED, "Mode change to STABILIZE failed: not in flight here"
        self._enter(new, now_ns)
        return mav.MAV_RESULT_ACCEPTED, ""

    def _enter(self, mode: Mode, now_ns: int) -> None:
        self.mode = mode
        self.target = None
        self.taking_off = False
        t = self.truth_ned()
        self.land_hold = (t.x, t.y) if self.position_ok(now_ns) else None
        self.rtl_phase = "climb" if mode == Mode.RTL else ""
        home_d = self.home.z if self.home is not None else 0.0
        self.rtl_d = min(t.z, home_d - self.p.rtl_alt)  # at least RTL_ALT above home
        if mode == Mode.GUIDED and not self.landed:
            self.target = Target(t.x, t.y, t.z, stamp_ns=now_ns)  # hold here

    def arm(self, now_ns: int, force: bool = False) -> Reply:
        if self.armed:
            return mav.MAV_RESULT_ACCEPTED, ""
        if self.mode in (Mode.LAND, Mode.RTL):
            return mav.MAV_RESULT_FAILED, "Arm: Mode not armable"
        if not force:
            if self.mode == Mode.GUIDED and not self.position_ok(now_ns):
                return mav.MAV_RESULT_FAILED, "PreArm: Need Position Estimate"
            if self.battery_pct() < self.p.battery_arm_pct:
                return mav.MAV_RESULT_FAILED, "PreArm: Battery below minimum arming capacity"
            if "gcs" in self.failsafe:
                return mav.MAV_RESULT_FAILED, "PreArm: GCS failsafe on"
        self.armed = True
        self.landed = self.drone.on_ground
        self.landed_since_ns = now_ns
        self.home = self.truth_ned()
        self.failsafe.discard("battery_low")
        self._say("Arming motors", mav.MAV_SEVERITY_INFO)
        return mav.MAV_RESULT_ACCEPTED, ""

    def disarm(self, now_ns: int, force: bool = False, why: str = "") -> Reply:
        if not self.armed:
            return mav.MAV_RESULT_ACCEPTED, ""
        if not self.landed and not force:
            return mav.MAV_RESULT_FAILED, "Disarm: not landed"
        self.armed = False
        self.taking_off = False
        self.target = None
        self._say(f"Disarming motors{': ' + why if why else ''}", mav.MAV_SEVERITY_INFO)
        return mav.MAV_RESULT_ACCEPTED, ""

    def takeoff(self, height: float, now_ns: int, confirmation: int = 0) -> Reply:
        if not math.isfinite(height) or height <= 0.0:
            return mav.MAV_RESULT_DENIED, "Takeoff: height must be > 0"
        if height > self.p.ceiling:
            return mav.MAV_RESULT_DENIED, f"Takeoff: above fence ({self.p.ceiling:g} m)"
        if not self.armed:
            return mav.MAV_RESULT_FAILED, "Takeoff: not armed"
        if self.mode != Mode.GUIDED:
            return mav.MAV_RESULT_FAILED, f"Takeoff: not in GUIDED ({self.mode.name})"
        home_d = self.home.z if self.home is not None else 0.0
        if not self.landed:
            same = abs(self.takeoff_d - (home_d - height)) < 1e-3
            if confirmation > 0 and self.taking_off and same:
                return mav.MAV_RESULT_ACCEPTED, ""  # a retransmission of the takeoff under way
            return mav.MAV_RESULT_FAILED, "Takeoff: already flying"
        t = self.truth_ned()
        self.takeoff_d = home_d - height
        self.target = Target(t.x, t.y, self.takeoff_d, stamp_ns=now_ns)
        self.taking_off = True
        self.landed = False
        return mav.MAV_RESULT_ACCEPTED, ""

    def position_target(self, frame: int, type_mask: int, pos: tuple[float, float, float],
                        vel: tuple[float, float, float], yaw: float, now_ns: int) -> str:
        """SET_POSITION_TARGET_LOCAL_NED; returns "" if taken, else why it was ignored."""
        why = self._check_target(frame, type_mask, pos, vel, yaw)
        if why:
            self._count(f"target_{why}")
            return why
        use_pos = not type_mask & 0b111
        use_vel = not type_mask & 0b111000
        heading = None if type_mask & mav.POSITION_TARGET_TYPEMASK_YAW_IGNORE else yaw
        cur = self.truth_ned()
        if use_pos:
            vn, ve, vd = vel if use_vel else (0.0, 0.0, 0.0)
            self.target = Target(pos[0], pos[1], pos[2], vn, ve, vd, heading, stamp_ns=now_ns)
        else:
            self.target = Target(cur.x, cur.y, cur.z, vel[0], vel[1], vel[2], heading,
                                 velocity_only=True, stamp_ns=now_ns)
        self.taking_off = False
        return ""

    def _check_target(self, frame: int, type_mask: int, pos: tuple[float, float, float],
                      vel: tuple[float, float, float], yaw: float) -> str:
        if self.mode != Mode.GUIDED:
            return "not_guided"
        if not self.armed or self.landed:
            return "not_flying"  # GUIDED needs a takeoff first, as in ArduCopter
        if frame != mav.MAV_FRAME_LOCAL_NED:
            return "frame"
        use_pos = not type_mask & 0b111
        use_vel = not type_mask & 0b111000
        if not use_pos and not use_vel:
            return "mask"
        values = (pos if use_pos else ()) + (vel if use_vel else ()) + (yaw,)
        if not all(math.isfinite(v) for v in values):
            return "invalid"
        if use_pos and -pos[2] > self.p.ceiling:
            return "fence"
        return ""

    # --- the loop ----------------------------------------------------------------------
    def step(self, dt: float, now_ns: int) -> None:
        """One control period: failsafes, the mode's velocity command, the body, landing."""
        if not self.boot_ns:
            self.boot_ns = now_ns
        self._failsafes(now_ns)
        vn, ve, vd, yaw = self._control(dt, now_ns) if self.armed else (0.0, 0.0, 0.0, None)
        w = frames.ned_to_world(vn, ve, vd)
        wyaw = None if yaw is None else frames.yaw_ned_to_world(yaw)
        self.drone.step(dt, w.x, w.y, w.z, wyaw, self.armed)
        self._land_detector(now_ns)

    def _failsafes(self, now_ns: int) -> None:
        p = self.p
        if (self.armed and self.last_gcs_ns and "gcs" not in self.failsafe
                and now_ns - self.last_gcs_ns > p.link_timeout_s * NS):
            self.failsafe.add("gcs")
            self._say("Failsafe: GCS lost", mav.MAV_SEVERITY_CRITICAL)
            if self.landed:
                self.disarm(now_ns, why="GCS failsafe")
            elif p.link_action == "rtl" and self.position_ok(now_ns) and self.home is not None:
                self._enter(Mode.RTL, now_ns)
            elif self.mode != Mode.LAND:
                self._enter(Mode.LAND, now_ns)
        if self.position_ok(now_ns):
            self.no_position_since_ns = 0
            self.failsafe.discard("ekf")
        else:
            if not self.no_position_since_ns:
                self.no_position_since_ns = now_ns
            if (self.armed and not self.landed and "ekf" not in self.failsafe
                    and now_ns - self.no_position_since_ns > p.ekf_failsafe_s * NS):
                self.failsafe.add("ekf")
                self._say("EKF failsafe: no position", mav.MAV_SEVERITY_CRITICAL)
                if self.mode != Mode.LAND:
                    self._enter(Mode.LAND, now_ns)
        pct = self.battery_pct()
        if self.armed and not self.landed:
            if pct <= p.battery_critical_pct and "battery_critical" not in self.failsafe:
                self.failsafe.add("battery_critical")
                self._say("Battery critical: landing", mav.MAV_SEVERITY_CRITICAL)
                if self.mode != Mode.LAND:
                    self._enter(Mode.LAND, now_ns)
            elif pct <= p.battery_low_pct and not self.failsafe & {"battery_low",
                                                                  "battery_critical"}:
                self.failsafe.add("battery_low")
                self._say("Battery low: returning", mav.MAV_SEVERITY_CRITICAL)
                if self.mode == Mode.GUIDED and self.position_ok(now_ns) and self.home is not None:
                    self._enter(Mode.RTL, now_ns)

    def _control(self, dt: float, now_ns: int) -> tuple[float, float, float, float | None]:
        """The velocity command (NED) and heading of the current mode."""
        p = self.p
        t = self.truth_ned()
        if self.mode == Mode.GUIDED:
            tg = self.target
            if tg is None or self.landed:
                return 0.0, 0.0, 0.0, None
            if tg.velocity_only:
                if now_ns - tg.stamp_ns > p.velocity_timeout_s * NS:
                    self.target = Target(t.x, t.y, t.z, stamp_ns=now_ns)  # stop and hold
                    return 0.0, 0.0, 0.0, None
                return tg.vn, tg.ve, tg.vd, tg.yaw
            if self.taking_off and abs(t.z - self.takeoff_d) <= p.takeoff_done_m:
                self.taking_off = False
            if tg.vn or tg.ve or tg.vd:  # a moving target: carried along by its velocity
                if now_ns - tg.stamp_ns > p.velocity_timeout_s * NS:
                    tg.vn = tg.ve = tg.vd = 0.0
                tg.n += tg.vn * dt
                tg.e += tg.ve * dt
                tg.d += tg.vd * dt
            return (*self._fly_to(t, tg.n, tg.e, tg.d, (tg.vn, tg.ve, tg.vd)), tg.yaw)
        if self.mode == Mode.LAND:
            return (*self._descend(t), None)
        if self.mode == Mode.RTL:
            return (*self._rtl(t), None)
        return 0.0, 0.0, 0.0, None  # STABILIZE on the ground: idle

    def _fly_to(self, t: frames.Vec3, n: float, e: float, d: float,
                ff: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> tuple[float, float, float]:
        p = self.p
        en, ee = n - t.x, e - t.y
        dist = math.hypot(en, ee)
        vn = ve = 0.0
        if dist > 1e-9:
            speed = min(p.speed_xy, sqrt_controller(dist, p.pos_gain, p.accel_xy))
            vn, ve = en / dist * speed, ee / dist * speed
        vn, ve = vn + ff[0], ve + ff[1]
        h = math.hypot(vn, ve)
        if h > p.speed_xy:
            vn, ve = vn * p.speed_xy / h, ve * p.speed_xy / h
        vd = sqrt_controller(d - t.z, p.pos_gain, p.accel_z) + ff[2]
        return vn, ve, max(-p.speed_up, min(p.speed_down, vd))

    def _descend(self, t: frames.Vec3) -> tuple[float, float, float]:
        if self.land_hold is None:
            return 0.0, 0.0, self.p.land_speed  # no position: straight down, drifting
        vn, ve, _ = self._fly_to(t, self.land_hold[0], self.land_hold[1], t.z)
        return vn, ve, self.p.land_speed

    def _rtl(self, t: frames.Vec3) -> tuple[float, float, float]:
        """Climb to the return height, fly home at it, then land there."""
        home = self.home or t
        if self.rtl_phase == "climb":
            if t.z <= self.rtl_d + 0.05:
                self.rtl_phase = "return"
            return self._fly_to(t, t.x, t.y, self.rtl_d)
        if self.rtl_phase == "return":
            if math.hypot(home.x - t.x, home.y - t.y) <= 0.05:
                self.rtl_phase = "land"
                self.land_hold = (home.x, home.y)
            return self._fly_to(t, home.x, home.y, self.rtl_d)
        return self._descend(t)

    def _land_detector(self, now_ns: int) -> None:
        d = self.drone
        still = d.on_ground and d.speed < 0.1
        if not still:
            self.still_since_ns = 0
        elif not self.still_since_ns:
            self.still_since_ns = now_ns
        if not self.armed:
            self.landed = d.on_ground
            return
        if not self.landed and not self.taking_off and self.still_since_ns and (
                now_ns - self.still_since_ns >= self.p.land_detect_s * NS):
            self.landed = True
            self.landed_since_ns = now_ns
            self.target = None
            self._say("Landed", mav.MAV_SEVERITY_INFO)
        if not self.landed:
            return
        if self.mode in (Mode.LAND, Mode.RTL):
            self.disarm(now_ns, why="landed")
        elif not self.taking_off and now_ns - self.landed_since_ns >= self.p.disarm_delay_s * NS:
            self.disarm(now_ns, why="auto")
