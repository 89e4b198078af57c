"""minicity's world frame ↔ the autopilot's local NED frame, and body FLU ↔ FRD.

minicity's world frame is taken as ENU, the way MAVROS maps ROS frames to PX4/ArduPilot:
x = east, y = north, z = up (height above the floor), yaw counter-clockwise from +x. The
autopilot's local frame is NED with the same origin: north = y, east = x, down = −z, yaw
clockwise from north. The body frame is forward-left-up in the world and forward-right-down
for the autopilot, so roll keeps its sign and pitch flips (nose down is +pitch in FLU).

    world (x, y, z)  →  NED (y, x, −z)        yaw_ned = π/2 − yaw_world
    NED (n, e, d)    →  world (e, n, −d)      yaw_world = π/2 − yaw_ned

Every conversion is its own inverse up to the swap, and angles are wrapped to (−π, π].
"""

from __future__ import annotations

import math
from typing import NamedTuple


class Vec3(NamedTuple):
    x: float
    y: float
    z: float


class Euler(NamedTuple):
    """Roll, pitch, yaw [rad] (intrinsic Z-Y-X) of a body in a frame."""

    roll: float
    pitch: float
    yaw: float


def wrap(angle: float) -> float:
    """An angle in (−π, π]."""
    a = math.remainder(angle, math.tau)
    return math.pi if a == -math.pi else a


def world_to_ned(x: float, y: float, z: float) -> Vec3:
    """A world position or velocity (x east, y north, z up) as NED (north, east, down)."""
    return Vec3(y, x, -z)


def ned_to_world(n: float, e: float, d: float) -> Vec3:
    """A NED position or velocity as world (x east, y north, z up)."""
    return Vec3(e, n, -d)


def yaw_world_to_ned(yaw: float) -> float:
    """CCW from east → CW from north."""
    return wrap(math.pi / 2 - yaw)


def yaw_ned_to_world(yaw: float) -> float:
    """CW from north → CCW from east."""
    return wrap(math.pi / 2 - yaw)


def attitude_world_to_ned(att: Euler) -> Euler:
    """Attitude of a FLU body in ENU → of the same body as FRD in NED."""
    return Euler(att.roll, -att.pitch, yaw_world_to_ned(att.yaw))


def attitude_ned_to_world(att: Euler) -> Euler:
    return Euler(att.roll, -att.pitch, yaw_ned_to_world(att.yaw))


def quaternion_to_euler(qx: float, qy: float, qz: float, qw: float) -> Euler:
    """Z-Y-X Euler angles of a unit quaternion (normalised first; mocap noise is tolerated)."""
    norm = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    if norm < 1e-9:
        return Euler(0.0, 0.0, 0.0)
    qx, qy, qz, qw = qx / norm, qy / norm, qz / norm, qw / norm
    roll = math.atan2(2 * (qw * qx + qy * qz), 1 - 2 * (qx * qx + qy * qy))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (qw * qy - qz * qx))))
    yaw = math.atan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))
    return Euler(roll, pitch, yaw)


def euler_to_quaternion(att: Euler) -> tuple[float, float, float, float]:
    """(qx, qy, qz, qw) of Z-Y-X Euler angles."""
    cr, sr = math.cos(att.roll / 2), math.sin(att.roll / 2)
    cp, sp = math.cos(att.pitch / 2), math.sin(att.pitch / 2)
    cy, sy = math.cos(att.yaw / 2), math.sin(att.yaw / 2)
    return (
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    )
