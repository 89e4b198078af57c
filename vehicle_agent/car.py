"""The car: dimensions and drivetrain of a small 1:25 lab car, shared by physics and control.

Poses refer to the centre of the rear axle (the mocap rigid body's origin is calibrated there),
heading along the car. Full-scale equivalents (×25) in comments.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class CarParams:
    wheelbase: float = 0.075  # [m] (1.9 m)
    track: float = 0.06  # [m] (1.5 m)
    length: float = 0.10  # [m] body length (2.5 m)
    width: float = 0.07  # [m] (1.75 m)
    rear_overhang: float = 0.0125  # [m] rear axle to rear bumper
    max_steer: float = 0.45  # [rad] virtual centre wheel, ≈26° → min turning radius 0.16 m
    wheel_radius: float = 0.016  # [m]
    gear_ratio: float = 10.0  # motor turns per wheel turn
    pole_pairs: int = 2  # ERPM = mechanical RPM × pole pairs
    max_speed: float = 1.0  # [m/s] (90 km/h)

    def erpm(self, speed: float) -> float:
        """Motor electrical RPM for a wheel ground speed in m/s."""
        return speed / (2 * math.pi * self.wheel_radius) * 60.0 * self.gear_ratio * self.pole_pairs

    def speed(self, erpm: float) -> float:
        """Wheel ground speed in m/s for a motor ERPM."""
        return erpm / (60.0 * self.gear_ratio * self.pole_pairs) * 2 * math.pi * self.wheel_radius

    def centre_offset(self) -> float:
        """[m] from the rear axle forward to the body's geometric centre."""
        return self.length / 2 - self.rear_overhang


LAB_CAR = CarParams()
