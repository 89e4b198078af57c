"""Shared geometry of poses: yaw and its quaternion (every part that reads or writes a pose)."""

from __future__ import annotations

import math


def yaw_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation by `yaw` [rad] about +z (roll and pitch zero)."""
    half = 0.5 * yaw
    return 0.0, 0.0, math.sin(half), math.cos(half)


def quaternion_yaw(qx: float, qy: float, qz: float, qw: float) -> float:
    """Yaw [rad] of a unit quaternion (ZYX Euler convention), in (−π, π]."""
    return math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
