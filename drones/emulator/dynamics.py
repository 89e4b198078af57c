"""A small quadrotor as a point mass: what the autopilot's velocity commands do to the body.

The attitude and thrust loops are not modelled one by one; together they make the velocity
follow the command through a first-order lag (time constant `velocity_tau_s`), bounded by the
airframe's acceleration and speed limits. Tilt follows from the acceleration (a multirotor
tilts its thrust vector to accelerate sideways), the floor is at z = 0 (a body on it does not
slide), slow gusts push it around (an Ornstein–Uhlenbeck acceleration, seeded), and the
battery drains with the current the motors draw. Without thrust the body falls.

World frame (x east, y north, z up), yaw counter-clockwise from +x, attitude of the FLU body.
Pure and seeded; integrate at ≥ 100 Hz.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, field

G = 9.81  # [m/s²]
MAH_TO_AS = 3.6  # [A·s per mAh]


@dataclass(frozen=True, slots=True)
class DroneParams:
    velocity_tau_s: float = 0.15  # [s] velocity lag behind the command (attitude + thrust loops)
    max_accel_xy: float = 3.0  # [m/s²] horizontal (≈ 17° of tilt)
    max_accel_z: float = 3.0  # [m/s²]
    max_speed_xy: float = 2.0  # [m/s] the airframe's limit (the autopilot asks for less)
    max_climb: float = 1.5  # [m/s]
    max_descent: float = 1.5  # [m/s] under power
    max_yaw_rate: float = math.radians(120.0)  # [rad/s]
    max_tilt: float = math.radians(30.0)  # [rad]
    gust_accel: float = 0.03  # [m/s²] std. of the gust acceleration per axis (0: calm air)
    gust_tau_s: float = 1.0  # [s] its correlation time
    ground_epsilon: float = 0.005  # [m] at or below this height the body touches the floor
    # A 2S LiPo of a small lab quadrotor: ~12 min of hover on a full pack.
    cells: int = 2
    capacity_mah: float = 1000.0  # [mAh]
    cell_full_v: float = 4.2  # [V]
    cell_empty_v: float = 3.5  # [V] (linear in state of charge in between)
    resistance_ohm: float = 0.04  # [Ω] pack internal resistance (voltage sag)
    idle_current_a: float = 0.3  # [A] electronics
    spin_current_a: float = 1.0  # [A] armed, propellers at idle
    hover_current_a: float = 5.0  # [A] extra to hold its weight (scales with thrust)


@dataclass(slots=True)
class Drone:
    """The body's state. `step` advances it; everything else only reads."""

    params: DroneParams = field(default_factory=DroneParams)
    x: float = 0.0  # [m]
    y: float = 0.0  # [m]
    z: float = 0.0  # [m] height above the floor
    yaw: float = 0.0  # [rad]
    vx: float = 0.0  # [m/s]
    vy: float = 0.0
    vz: float = 0.0
    ax: float = 0.0  # [m/s²] acceleration over the last step
    ay: float = 0.0
    az: float = 0.0
    yaw_rate: float = 0.0  # [rad/s]
    roll: float = 0.0  # [rad] FLU body: + right side down
    pitch: float = 0.0  # [rad] FLU body: + nose down
    charge: float = 1.0  # state of charge, 0…1
    current_a: float = 0.0  # [A]
    hard_landings: int = 0  # touched the floor faster than 1 m/s
    rng: random.Random = field(default_factory=lambda: random.Random(0))
    _gust: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])  # unit-variance OU

    @property
    def on_ground(self) -> bool:
        return self.z <= self.params.ground_epsilon

    @property
    def speed(self) -> float:
        return math.sqrt(self.vx * self.vx + self.vy * self.vy + self.vz * self.vz)

    def voltage(self) -> float:
        """[V] at the pack's terminals: open-circuit voltage less the sag under load."""
        p = self.params
        ocv = p.cells * (p.cell_empty_v + (p.cell_full_v - p.cell_empty_v) * self.charge)
        return max(0.0, ocv - self.current_a * p.resistance_ohm)

    def step(self, dt: float, vx: float, vy: float, vz: float, yaw: float | None,
             thrust: bool) -> None:
        """Advance `dt` [s] toward the velocity command (vx, vy, vz) [m/s] and heading `yaw`
        (None: keep turning at no rate); `thrust` false means the motors are stopped."""
        if self.charge <= 0.0:
            thrust = False  # an empty pack cannot hold the drone up
        if self.on_ground and not (thrust and vz > 0.0):  # resting on the floor
            self.z = 0.0
            self.vx = self.vy = self.vz = self.ax = self.ay = self.az = 0.0
            self._turn(dt, None)
            self._tilt()
            self._drain(dt, thrust)
            return
        if thrust:
            ax, ay, az = self._commanded_accel(vx, vy, vz)
            g = self._gusts(dt)
            ax, ay, az = ax + g[0], ay + g[1], az + g[2]
        else:
            ax, ay, az = -0.3 * self.vx, -0.3 * self.vy, -G  # falling, a little drag
        nvx, nvy, nvz = self.vx + ax * dt, self.vy + ay * dt, self.vz + az * dt
        if thrust:
            nvx, nvy, nvz = self._limit_speed(nvx, nvy, nvz)
        self.x += 0.5 * (self.vx + nvx) * dt
        self.y += 0.5 * (self.vy + nvy) * dt
        self.z += 0.5 * (self.vz + nvz) * dt
        self.ax, self.ay, self.az = (nvx - self.vx) / dt, (nvy - self.vy) / dt, (nvz - self.vz) / dt
        self.vx, self.vy, self.vz = nvx, nvy, nvz
        if self.z <= 0.0:  # the floor: no sinking, no sliding
            if self.vz < -1.0:
                self.hard_landings += 1
            self.z = 0.0
            self.vx = self.vy = self.vz = 0.0
            self.ax = self.ay = self.az = 0.0
        self._turn(dt, yaw if thrust else None)
        self._tilt()
        self._drain(dt, thrust)

    def _commanded_accel(self, vx: float, vy: float, vz: float) -> tuple[float, float, float]:
        p = self.params
        ax = (vx - self.vx) / p.velocity_tau_s
        ay = (vy - self.vy) / p.velocity_tau_s
        az = (vz - self.vz) / p.velocity_tau_s
        h = math.hypot(ax, ay)
        if h > p.max_accel_xy:
            ax, ay = ax * p.max_accel_xy / h, ay * p.max_accel_xy / h
        return ax, ay, max(-p.max_accel_z, min(p.max_accel_z, az))

    def _limit_speed(self, vx: float, vy: float, vz: float) -> tuple[float, float, float]:
        p = self.params
        h = math.hypot(vx, vy)
        if h > p.max_speed_xy:
            vx, vy = vx * p.max_speed_xy / h, vy * p.max_speed_xy / h
        return vx, vy, max(-p.max_descent, min(p.max_climb, vz))

    def _gusts(self, dt: float) -> tuple[float, float, float]:
        p = self.params
        if p.gust_accel <= 0.0:
            return 0.0, 0.0, 0.0
        decay = math.exp(-dt / p.gust_tau_s)
        kick = math.sqrt(1.0 - decay * decay)
        for i in range(3):
            self._gust[i] = self._gust[i] * decay + kick * self.rng.gauss(0.0, 1.0)
        return (p.gust_accel * self._gust[0], p.gust_accel * self._gust[1],
                p.gust_accel * self._gust[2])

    def _turn(self, dt: float, yaw: float | None) -> None:
        if yaw is None or self.on_ground:
            self.yaw_rate = 0.0
            return
        err = math.remainder(yaw - self.yaw, math.tau)
        limit = self.params.max_yaw_rate
        self.yaw_rate = max(-limit, min(limit, 3.0 * err))  # [rad/s] a P loop on heading
        self.yaw = math.remainder(self.yaw + self.yaw_rate * dt, math.tau)

    def _tilt(self) -> None:
        """Thrust must point along (a − g): forward acceleration needs nose down, leftward
        acceleration needs the left side down (negative FLU roll)."""
        if self.on_ground:
            self.roll = self.pitch = 0.0
            return
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        forward = self.ax * c + self.ay * s
        left = -self.ax * s + self.ay * c
        up = max(0.1, G + self.az)
        limit = self.params.max_tilt
        self.pitch = max(-limit, min(limit, math.atan2(forward, up)))
        self.roll = max(-limit, min(limit, -math.atan2(left, up)))

    def _drain(self, dt: float, thrust: bool) -> None:
        p = self.params
        current = p.idle_current_a
        if thrust:
            current += p.spin_current_a
            if not self.on_ground:
                current += p.hover_current_a * max(0.0, (G + self.az) / G)
        self.current_a = current
        self.charge = max(0.0, self.charge - current * dt / (p.capacity_mah * MAH_TO_AS))
