"""The aerial agent's MAVLink side: decoded messages → the core, the core's actions → messages.

No sockets (the shell has them), so lockstep tests can join an agent and an emulated vehicle
message by message. Only the autopilot of `target_system` (component `target_component`) is
listened to; what other ground stations, companions or gimbals on the same link send is
counted (`foreign`) and left out, and so is telemetry with values no drone can have (NaN,
infinities, beyond `MAX_ABS`: `invalid`), which would poison the status. Positions cross the
world ↔ NED boundary here and nowhere else on the agent's side (`drone_frames`).

Setpoints go out as SET_POSITION_TARGET_LOCAL_NED in MAV_FRAME_LOCAL_NED with the type mask
3576 (position only: velocity, acceleration, yaw and yaw rate ignored), with the yaw bit
cleared when a heading is asked for, and the velocity bits cleared when a moving target
carries its velocity as feed-forward.
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as mav

from drones import frames
from drones.agent.core import Action, AerialCore, SendCommand, SendSetpoint
from schemas.vehicle import MocapPose

POSITION_ONLY = 3576  # ignore vx vy vz (bits 3–5), afx afy afz (6–8), yaw (10), yaw rate (11)
USE_VELOCITY = 0b111000  # clear these to use vx vy vz
USE_YAW = mav.POSITION_TARGET_TYPEMASK_YAW_IGNORE  # clear this to use yaw
NS = 1_000_000_000
UNKNOWN_COVARIANCE = (math.nan,) + (0.0,) * 20  # MAVLink: covariance[0] NaN = unknown
MAX_ABS = 1e6  # [m, m/s, rad] telemetry beyond this (or not finite) is dropped as invalid


def type_mask(sp: SendSetpoint) -> int:
    mask = POSITION_ONLY
    if sp.velocity:
        mask &= ~USE_VELOCITY
    if sp.yaw is not None:
        mask &= ~USE_YAW
    return mask


class AgentMavlink:
    def __init__(self, core: AerialCore, target_system: int, target_component: int = 1,
                 vision_hz: float = 50.0) -> None:
        self.core = core
        self.target_system = target_system
        self.target_component = target_component
        self.vision_period_ns = int(NS / vision_hz) if vision_hz > 0 else 0
        self.boot_ns = 0
        self.counters: dict[str, int] = {"rx": 0, "foreign": 0, "invalid": 0, "vision": 0}
        self._last_vision_ns = 0

    def receive(self, msg: mav.MAVLink_message, now_ns: int) -> None:
        """Hand one message from the link to the core."""
        self.counters["rx"] += 1
        if (msg.get_srcSystem(), msg.get_srcComponent()) != (self.target_system,
                                                              self.target_component):
            self.counters["foreign"] += 1  # another ground station, a companion, a gimbal
            return
        core = self.core
        kind = msg.get_type()
        if kind == "HEARTBEAT":
            if msg.type == mav.MAV_TYPE_GCS or msg.autopilot == mav.MAV_AUTOPILOT_INVALID:
                self.counters["foreign"] += 1
                return
            core.on_heartbeat(msg.custom_mode, msg.base_mode, msg.system_status, now_ns)
        elif kind == "LOCAL_POSITION_NED":
            if self._valid(msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz):
                core.on_local_position(msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz, now_ns)
        elif kind == "ATTITUDE":
            if self._valid(msg.yaw):
                core.on_attitude(msg.yaw, now_ns)
        elif kind == "EXTENDED_SYS_STATE":
            core.on_extended_state(msg.landed_state)
        elif kind == "SYS_STATUS":
            core.on_sys_status(msg.voltage_battery, msg.battery_remaining)
        elif kind == "STATUSTEXT":
            text = msg.text if isinstance(msg.text, str) else msg.text.decode(errors="replace")
            core.on_text(text.rstrip("\x00"), now_ns)
        elif kind == "COMMAND_ACK":
            core.on_ack(msg.command, msg.result, now_ns)

    def _valid(self, *values: float) -> bool:
        if all(math.isfinite(v) and abs(v) <= MAX_ABS for v in values):
            return True
        self.counters["invalid"] += 1
        return False

    def messages(self, actions: list[Action], now_ns: int) -> list[mav.MAVLink_message]:
        """The MAVLink messages that carry out the core's actions."""
        out: list[mav.MAVLink_message] = []
        for a in actions:
            if isinstance(a, SendCommand):
                out.append(mav.MAVLink_command_long_message(
                    self.target_system, self.target_component, a.command, a.confirmation,
                    *a.params))
            else:
                out.append(self.setpoint(a, now_ns))
        return out

    def setpoint(self, sp: SendSetpoint, now_ns: int) -> mav.MAVLink_message:
        pos = frames.world_to_ned(sp.x, sp.y, sp.z)
        vel = frames.world_to_ned(sp.vx, sp.vy, sp.vz)
        yaw = frames.yaw_world_to_ned(sp.yaw) if sp.yaw is not None else 0.0
        return mav.MAVLink_set_position_target_local_ned_message(
            self._boot_ms(now_ns), self.target_system, self.target_component,
            mav.MAV_FRAME_LOCAL_NED, type_mask(sp), pos.x, pos.y, pos.z, vel.x, vel.y, vel.z,
            0.0, 0.0, 0.0, yaw, 0.0)

    def origin(self, lat_deg: float, lon_deg: float, alt_m: float, now_ns: int
               ) -> mav.MAVLink_message:
        """SET_GPS_GLOBAL_ORIGIN: where local NED (0, 0, 0) is on Earth. Without a GPS,
        ArduPilot's EKF estimates no position until it is told this once."""
        return mav.MAVLink_set_gps_global_origin_message(
            self.target_system, round(lat_deg * 1e7), round(lon_deg * 1e7), round(alt_m * 1000),
            now_ns // 1000)

    def heartbeat(self) -> mav.MAVLink_heartbeat_message:
        """The ground side's HEARTBEAT (a GCS, not an autopilot)."""
        return mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0,
                                             mav.MAV_STATE_ACTIVE, 3)

    def vision(self, pose: MocapPose) -> mav.MAVLink_vision_position_estimate_message | None:
        """The drone's mocap pose as the autopilot's external-vision input (NED, FRD), at
        most at `vision_hz`; None for a pose to leave out (untracked, or too soon)."""
        if not pose.tracked or not self.vision_period_ns:
            return None
        if pose.capture_ns - self._last_vision_ns < self.vision_period_ns * 9 // 10:
            return None
        self._last_vision_ns = pose.capture_ns
        p = frames.world_to_ned(pose.x, pose.y, pose.z)
        att = frames.attitude_world_to_ned(
            frames.quaternion_to_euler(pose.qx, pose.qy, pose.qz, pose.qw))
        self.counters["vision"] += 1
        return mav.MAVLink_vision_position_estimate_message(
            pose.capture_ns // 1000, p.x, p.y, p.z, att.roll, att.pitch, att.yaw,
            UNKNOWN_COVARIANCE, 0)

    def _boot_ms(self, now_ns: int) -> int:
        if not self.boot_ns:
            self.boot_ns = now_ns
        return ((now_ns - self.boot_ns) // 1_000_000) & 0xFFFFFFFF
