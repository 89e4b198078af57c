"""The command shaper: normalised controls → the speed and steering angle a station sends.

The agent takes a speed set-point (its motor controller runs the speed loop), so pedals are
turned into one the way a car responds to them: the throttle accelerates, the brake
decelerates, lifting off coasts down (`pedal_mode: acceleration`); with `speed` the throttle
sets the speed directly (gamepad triggers). The set-point may lead the car's measured speed by
at most `windup` (a blocked car does not leap away when released), steering is rate-limited,
reverse is a toggle that only engages at standstill. The deadman released means speed 0 and
deadman false (the agent brakes), and the set-point starts from rest when it is held again.
The agent applies its own limits and watchdogs again: these are the station's. Pure.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Literal

from driver_station.controls import Controls


@dataclass(frozen=True, slots=True)
class ShaperParams:
    max_speed: float = 0.5  # [m/s] forward (12.5 m/s = 45 km/h full scale)
    max_reverse: float = 0.2  # [m/s]
    max_steer: float = 0.40  # [rad] front-wheel angle at full lock (the agent's limit)
    accel: float = 0.45  # [m/s²] full throttle
    brake: float = 1.0  # [m/s²] full brake
    coast: float = 0.1  # [m/s²] rolling down with both pedals released
    steer_rate: float = 2.0  # [rad/s] how fast the commanded angle may change
    windup: float = 0.15  # [m/s] set-point lead over the measured speed
    pedal_mode: Literal["acceleration", "speed"] = "acceleration"

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True, slots=True)
class Shaped:
    """What goes into a ManualCommand."""

    speed: float  # [m/s] negative in reverse
    steer: float  # [rad] positive left
    deadman: bool


@dataclass(slots=True)
class Shaper:
    params: ShaperParams = ShaperParams()
    speed: float = 0.0  # [m/s] set-point magnitude
    steer: float = 0.0  # [rad]
    reverse: bool = False

    def step(self, c: Controls, dt: float, measured: float | None = None) -> Shaped:
        """One period of `dt` seconds; `measured` is the car's speed [m/s] when known."""
        p = self.params
        dt = max(0.0, min(dt, 0.1))
        target_steer = max(-1.0, min(1.0, c.steer)) * p.max_steer
        self.steer = _toward(self.steer, target_steer, p.steer_rate * dt)
        if "reverse" in c.actions and self.speed < 0.01 and (
                measured is None or abs(measured) < 0.02):
            self.reverse = not self.reverse
        if not c.deadman:
            self.speed = 0.0
            return Shaped(0.0, self.steer, False)
        top = p.max_reverse if self.reverse else p.max_speed
        throttle, brake = _unit(c.throttle), _unit(c.brake)
        if p.pedal_mode == "speed":
            target = throttle * top * (1.0 - brake)
            rate = p.accel if target > self.speed else p.coast + brake * p.brake
            self.speed = _toward(self.speed, target, rate * dt)
        else:
            acc = throttle * p.accel - brake * p.brake - (p.coast if throttle < 0.01 else 0.0)
            self.speed += acc * dt
        if measured is not None:
            self.speed = min(self.speed, abs(measured) + p.windup)
        self.speed = max(0.0, min(top, self.speed))
        return Shaped(-self.speed if self.reverse else self.speed, self.steer, True)

    def direct(self, speed: float, steer: float, deadman: bool) -> Shaped:
        """A driver model's own speed and angle, within the station's limits."""
        p = self.params
        self.speed = max(0.0, min(p.max_speed, speed)) if math.isfinite(speed) else 0.0
        self.steer = max(-p.max_steer, min(p.max_steer, steer)) if math.isfinite(steer) else 0.0
        if not deadman:
            self.speed = 0.0
        return Shaped(self.speed, self.steer, deadman)


def _unit(x: float) -> float:
    return max(0.0, min(1.0, x)) if math.isfinite(x) else 0.0


def _toward(x: float, target: float, step: float) -> float:
    if target > x:
        return min(target, x + step)
    return max(target, x - step)
