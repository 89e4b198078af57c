"""The steering servo: angle commands with a rate limit and range, and a fail-safe.

After `failsafe_s` (100 ms) without a command the servo centres the wheels and raises its
fail-safe flag until commands come again, as the servo firmware does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from vehicle_agent.car import LAB_CAR


@dataclass(frozen=True, slots=True)
class ServoParams:
    max_angle: float = LAB_CAR.max_steer  # [rad]
    rate: float = 6.0  # [rad/s] slew limit (≈0.17 s per 60°)
    failsafe_s: float = 0.1  # [s]


@dataclass(slots=True)
class Servo:
    params: ServoParams = field(default_factory=ServoParams)
    angle: float = 0.0  # [rad] actual
    target: float = 0.0  # [rad]
    enabled: bool = False
    failsafe: bool = False
    last_command: float = -math.inf  # [s]

    def command(self, angle: float, enable: bool, now: float) -> None:
        lim = self.params.max_angle
        self.target = max(-lim, min(lim, angle)) if enable else 0.0
        self.enabled = enable
        self.failsafe = False
        self.last_command = now

    def step(self, dt: float, now: float) -> None:
        if now - self.last_command > self.params.failsafe_s:
            if not self.failsafe and self.last_command > -math.inf:
                self.failsafe = True
            self.target, self.enabled = 0.0, False
        max_move = self.params.rate * dt
        self.angle += max(-max_move, min(max_move, self.target - self.angle))
