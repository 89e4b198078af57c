"""The emulated drone's MAVLink face: messages in → the autopilot core → messages out.

No sockets and no clock of its own (the emulator's shell brings both), so the same object
serves the `drone-emulator` process and lockstep tests. It answers COMMAND_LONG with
COMMAND_ACK (a STATUSTEXT first when there is a reason, as ArduPilot does), takes SET_MODE,
SET_POSITION_TARGET_LOCAL_NED, VISION_POSITION_ESTIMATE, SET_GPS_GLOBAL_ORIGIN (recorded and
echoed as GPS_GLOBAL_ORIGIN; the emulated EKF does not need it) and the GCS's HEARTBEAT, and
produces the streams the autopilot has due: HEARTBEAT, SYS_STATUS, ATTITUDE,
LOCAL_POSITION_NED (only while it has a position estimate, like ArduPilot), EXTENDED_SYS_STATE
and HOME_POSITION on request. Messages addressed to another system are counted and ignored.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import ardupilotmega as mav

from drones import frames
from drones.emulator.autopilot import Autopilot

# SYS_STATUS sensor bits this airframe has (gyro, accelerometer, magnetometer, barometer,
# motor outputs, battery, the vision position input, the pre-arm check).
SENSORS = (mav.MAV_SYS_STATUS_SENSOR_3D_GYRO | mav.MAV_SYS_STATUS_SENSOR_3D_ACCEL
           | mav.MAV_SYS_STATUS_SENSOR_3D_MAG | mav.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
           | mav.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS | mav.MAV_SYS_STATUS_SENSOR_BATTERY
           | mav.MAV_SYS_STATUS_SENSOR_VISION_POSITION | mav.MAV_SYS_STATUS_PREARM_CHECK)


@dataclass(slots=True)
class SetpointLog:
    """When each SET_POSITION_TARGET_LOCAL_NED arrived (for the latency benchmark)."""

    enabled: bool = False
    limit: int = 100_000
    rows: list[tuple[int, float, float, float, str]] = field(default_factory=list)

    def add(self, recv_ns: int, n: float, e: float, d: float, ignored: str) -> None:
        if self.enabled and len(self.rows) < self.limit:
            self.rows.append((recv_ns, n, e, d, ignored))


class VehicleMavlink:
    """One emulated vehicle (system `ap.sysid`, component 1) as its MAVLink peers see it."""

    def __init__(self, ap: Autopilot) -> None:
        self.ap = ap
        self.counters: dict[str, int] = {}
        self.setpoints = SetpointLog()
        self.origin: tuple[int, int, int] | None = None  # EKF origin: lat, lon [1e-7°], alt [mm]
        self._out: list[mav.MAVLink_message] = []

    def _count(self, what: str) -> None:
        self.counters[what] = self.counters.get(what, 0) + 1

    def _for_me(self, target_system: int, target_component: int) -> bool:
        if target_system not in (0, self.ap.sysid) or target_component not in (
                0, mav.MAV_COMP_ID_AUTOPILOT1):
            self._count("not_for_me")
            return False
        return True

    def _ack(self, msg: mav.MAVLink_message, command: int, result: int, reason: str) -> None:
        if reason:
            self._out.append(mav.MAVLink_statustext_message(
                mav.MAV_SEVERITY_WARNING, reason.encode()[:50]))
        self._out.append(mav.MAVLink_command_ack_message(
            command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()))

    def receive(self, msg: mav.MAVLink_message, recv_ns: int) -> None:
        """Take one message (received at `recv_ns`); replies wait in `outgoing`."""
        kind = msg.get_type()
        ap = self.ap
        if kind == "HEARTBEAT":
            ap.on_heartbeat(msg.get_srcSystem(), msg.type, recv_ns)
        elif kind == "COMMAND_LONG":
            if self._for_me(msg.target_system, msg.target_component):
                params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5,
                          msg.param6, msg.param7)
                result, reason = ap.command(msg.command, params, recv_ns, msg.confirmation)
                self._ack(msg, msg.command, result, reason)
        elif kind == "SET_MODE":
            if self._for_me(msg.target_system, 0):
                if msg.base_mode & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                    result, reason = ap.set_mode(msg.custom_mode, recv_ns)
                else:
                    result, reason = mav.MAV_RESULT_DENIED, "Mode change: custom mode flag not set"
                self._ack(msg, mav.MAVLINK_MSG_ID_SET_MODE, result, reason)
        elif kind == "SET_POSITION_TARGET_LOCAL_NED":
            if self._for_me(msg.target_system, msg.target_component):
                ignored = ap.position_target(
                    msg.coordinate_frame, msg.type_mask, (msg.x, msg.y, msg.z),
                    (msg.vx, msg.vy, msg.vz), msg.yaw, recv_ns)
                self.setpoints.add(recv_ns, msg.x, msg.y, msg.z, ignored)
        elif kind == "SET_GPS_GLOBAL_ORIGIN":
            if self._for_me(msg.target_system, 0):  # ArduPilot takes the first one only
                if self.origin is None:
                    self.origin = (msg.latitude, msg.longitude, msg.altitude)
                    self._count("origin_set")
                self._out.append(mav.MAVLink_gps_global_origin_message(*self.origin))
        elif kind == "VISION_POSITION_ESTIMATE":
            ap.on_vision(msg.x, msg.y, msg.z, msg.yaw, msg.usec * 1000, recv_ns)
        else:
            self._count(f"ignored_{kind}")

    def outgoing(self, now_ns: int) -> list[mav.MAVLink_message]:
        """Replies, the autopilot's texts, and every stream due now."""
        out, self._out = self._out, []
        for severity, text in self.ap.texts:
            out.append(mav.MAVLink_statustext_message(severity, text.encode()[:50]))
        self.ap.texts.clear()
        for msg_id in self.ap.streams.due(now_ns):
            msg = self.stream(msg_id, now_ns)
            if msg is not None:
                out.append(msg)
        return out

    def stream(self, msg_id: int, now_ns: int) -> mav.MAVLink_message | None:
        """The current value of one streamed message (None: nothing to say now)."""
        ap = self.ap
        boot_ms = ((now_ns - (ap.boot_ns or now_ns)) // 1_000_000) & 0xFFFFFFFF
        if msg_id == mav.MAVLINK_MSG_ID_HEARTBEAT:
            return mav.MAVLink_heartbeat_message(
                mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_ARDUPILOTMEGA, ap.base_mode(),
                int(ap.mode), ap.system_status(), 3)
        if msg_id == mav.MAVLINK_MSG_ID_SYS_STATUS:
            health = SENSORS if ap.position_ok(now_ns) else (
                SENSORS & ~(mav.MAV_SYS_STATUS_SENSOR_VISION_POSITION
                            | mav.MAV_SYS_STATUS_PREARM_CHECK))
            d = ap.drone
            return mav.MAVLink_sys_status_message(
                SENSORS, SENSORS, health, 0, round(d.voltage() * 1000),
                round(d.current_a * 100), ap.battery_pct(), 0, 0, 0, 0, 0, 0)
        if msg_id == mav.MAVLINK_MSG_ID_ATTITUDE:
            att = ap.attitude_ned()
            return mav.MAVLink_attitude_message(boot_ms, att.roll, att.pitch, att.yaw,
                                                0.0, 0.0, -ap.drone.yaw_rate)
        if msg_id == mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED:
            if not ap.position_ok(now_ns):
                return None
            p, v = ap.truth_ned(), ap.velocity_ned()
            return mav.MAVLink_local_position_ned_message(boot_ms, p.x, p.y, p.z, v.x, v.y, v.z)
        if msg_id == mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE:
            return mav.MAVLink_extended_sys_state_message(mav.MAV_VTOL_STATE_UNDEFINED,
                                                          ap.landed_state())
        if msg_id == mav.MAVLINK_MSG_ID_HOME_POSITION:
            if ap.home is None:
                return None
            h = ap.home
            return mav.MAVLink_home_position_message(0, 0, round(-h.z * 1000), h.x, h.y, h.z,
                                                     (1.0, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0)
        return None

    def truth(self) -> tuple[float, float, float, float, float]:
        """(x, y, z, yaw, v) in the world frame; v is the speed along the heading."""
        d = self.ap.drone
        v = d.vx * math.cos(d.yaw) + d.vy * math.sin(d.yaw)
        return d.x, d.y, d.z, frames.wrap(d.yaw), v
