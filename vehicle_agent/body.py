"""The car body: a kinematic bicycle with Ackermann steering, with the imperfections of a real
small car so that tracking is not trivially perfect.

The state is the rear-axle pose. Imperfections: steering takes effect through a first-order
actuator lag and is off by the car's steering trim (wheels not straight at a centred servo),
yaw rate falls off with speed (understeer from tyre slip), and speed and yaw rate carry slowly
varying disturbances that grow with speed (uneven floor, wheel slip), each an
Ornstein–Uhlenbeck process. Seeded; pure; integrate it at ≥ 200 Hz.
"""

from __future__ import annotations

import functools
import math
import random
from dataclasses import dataclass, field

import numpy as np

from vehicle_agent.car import LAB_CAR, CarParams


@functools.lru_cache(maxsize=64)
def _ou_step(tau: float, dt: float) -> tuple[float, float]:
    """(decay, spread) of an OU step of `dt` (the physics' steps are mostly of one length)."""
    decay = math.exp(-dt / tau)
    return decay, math.sqrt(1.0 - decay * decay)


@dataclass(frozen=True, slots=True)
class BodyParams:
    car: CarParams = LAB_CAR
    steer_lag_s: float = 0.02  # [s] linkage and tyre lag behind the servo
    steer_trim: float = 0.0  # [rad] wheel angle at a centred servo (+ left)
    understeer: float = 0.15  # [s²/m²] yaw rate ÷ (1 + k v²)
    slip: float = 0.01  # mean relative longitudinal wheel slip
    speed_noise: float = 0.02  # std. of the relative speed disturbance
    speed_noise_tau: float = 0.5  # [s] its correlation time
    yaw_noise: float = 0.1  # [rad/s per m/s] std. of the yaw-rate disturbance
    yaw_noise_tau: float = 0.3  # [s]


@dataclass(slots=True)
class Body:
    params: BodyParams = field(default_factory=BodyParams)
    x: float = 0.0  # [m] rear axle
    y: float = 0.0
    yaw: float = 0.0  # [rad]
    v: float = 0.0  # [m/s] ground speed
    steer: float = 0.0  # [rad] effective wheel angle
    rng: random.Random = field(default_factory=lambda: random.Random(0))
    _speed_dist: float = 0.0  # OU states, unit variance
    _yaw_dist: float = 0.0
    _normals: list[float] = field(default_factory=list)  # drawn ahead, taken from the end
    _gen: np.random.Generator | None = None  # seeded from `rng` at the first draw

    def _normal(self) -> float:
        """A standard normal, drawn in blocks (one at a time, `random.gauss` was 3 % of a
        50-car city: the physics takes two a step, 250 steps a second, for every car)."""
        if not self._normals:
            if self._gen is None:
                self._gen = np.random.default_rng(self.rng.getrandbits(64))
            self._normals = self._gen.standard_normal(1024).tolist()
        return self._normals.pop()

    def _ou(self, value: float, tau: float, dt: float) -> float:
        """One exact step of a unit-variance Ornstein–Uhlenbeck process."""
        decay, spread = _ou_step(tau, dt)
        return value * decay + spread * self._normal()

    def step(self, dt: float, wheel_speed: float, servo_angle: float) -> None:
        p = self.params
        self.steer += (servo_angle + p.steer_trim - self.steer) * min(1.0, dt / p.steer_lag_s)
        self._speed_dist = self._ou(self._speed_dist, p.speed_noise_tau, dt)
        self._yaw_dist = self._ou(self._yaw_dist, p.yaw_noise_tau, dt)
        v = wheel_speed * (1.0 - p.slip + p.speed_noise * self._speed_dist)
        yaw_rate = v * math.tan(self.steer) / p.car.wheelbase / (1.0 + p.understeer * v * v)
        yaw_rate += p.yaw_noise * abs(v) * self._yaw_dist
        mid = self.yaw + 0.5 * yaw_rate * dt
        self.x += v * math.cos(mid) * dt
        self.y += v * math.sin(mid) * dt
        self.yaw = math.remainder(self.yaw + yaw_rate * dt, math.tau)
        self.v = v

    def ackermann(self) -> tuple[float, float]:
        """(left, right) front wheel angles for the virtual centre angle (for display)."""
        if abs(self.steer) < 1e-9:
            return 0.0, 0.0
        c = self.params.car
        radius = c.wheelbase / math.tan(self.steer)
        return (math.atan(c.wheelbase / (radius - c.track / 2)),
                math.atan(c.wheelbase / (radius + c.track / 2)))
