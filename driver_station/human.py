"""A stand-in human driver, so experiments include human-like cars without a person: it
produces the speed and steering angle a person at a station would. Pure and seeded.

Longitudinal: Treiber's Human Driver Model (Treiber, Kesting, Helbing, Physica A 360:71, 2006)
on top of IDM (`mainframe.idm`):
- reaction time T' (drawn in 0.4–1.2 s): the acceleration applied at t is decided from what
  was perceived at t − T' (interpolated between steps);
- estimation errors, each a unit-variance Ornstein–Uhlenbeck process w with correlation time
  τ̃: gap  s_est = s · exp(V_s w_s),  closing speed  Δv_est = Δv − s σ_r w_r,  own speed
  v_est = v (1 + σ_v w_v);
- temporal anticipation: the gap seen T' ago is extrapolated over T' at constant speeds,
  s' = s_est − T' Δv_est, the leader's speed kept. The driver's own speed is not delayed: a
  driver knows what the car is doing from the pedal and the seat. (HDM extrapolates it as
  v(t − T') + T' a(t − T'); at 1:25 with the testbed's a = 0.45 m/s² that term is as large as
  v0 itself and the driver oscillates between full throttle and full brake.)
- a time headway of at least T' + `headway_margin_s`: slower drivers keep longer headways;
  with T' above the testbed's T = 1 s a hard-braking leader is otherwise hit.
The acceleration is integrated into the speed set-point the station sends.

Lateral: pure pursuit of the point `lookahead` ahead on the path, δ = atan(2 L sin α / d),
from the pose perceived `steer_delay` ago (drawn in 0.2–0.4 s). The lookahead time grows with
the delay (0.74 s at 0.2 s, 1.18 s at 0.4 s): with a fixed one, the slowest drivers weave by
up to 16 cm on the roundabout, with this about 4.5 cm at worst (seeds 0–7, 0.5 m/s).

A leader is any car whose body centre is within the lane (`lane_half_width` of the path)
ahead within `view_range`, whatever its heading: a car crossing the lane is braked for. Its
speed counts along the path (≥ 0); its extent along the path from its heading. The end of an
open path is a stopped leader.
"""

from __future__ import annotations

import math
import random
from collections import deque
from dataclasses import dataclass, field, replace

from driver_station.right_of_way import RightOfWay
from mainframe.idm import TESTBED, IdmParams, acceleration
from mainframe.roadmap import Path
from vehicle_agent.car import LAB_CAR, CarParams

DESIRED_MIN = 0.02  # [m/s] the least desired speed IDM is given (0 is held by the cap)
REACTION_RANGE = (0.4, 1.2)  # [s] T'
STEER_DELAY_RANGE = (0.2, 0.4)  # [s]


@dataclass(frozen=True, slots=True)
class HumanParams:
    idm: IdmParams = TESTBED
    reaction_s: float = 0.8  # [s] T'
    steer_delay_s: float = 0.3  # [s]
    gap_noise: float = 0.1  # V_s: relative error of the gap estimate (Treiber: 0.1)
    closing_noise: float = 0.01  # [1/s] σ_r: error of the estimated inverse time to collision
    speed_noise: float = 0.03  # σ_v: relative error of the own speed estimate
    noise_tau_s: float = 20.0  # [s] τ̃: correlation time of the estimation errors (Treiber)
    headway_margin_s: float = 0.4  # [s] time headway kept ≥ T' + this (see HumanDriver)
    lookahead_s: float = 0.3  # [s] pure-pursuit lookahead time: this ...
    lookahead_per_delay: float = 2.2  # ... + this × steer_delay_s (look further when slower)
    lookahead_min: float = 0.25  # [m] ... and at least this
    view_range: float = 3.0  # [m] how far ahead a leader is looked for
    lane_half_width: float = 0.10  # [m] a car whose centre is this near the path is in the lane
    windup: float = 0.1  # [m/s] set-point lead over the perceived speed
    gap_accept_s: float = 2.0  # [s] critical gap at a yield or stop sign (right_of_way.py)
    car: CarParams = LAB_CAR

    @staticmethod
    def draw(seed: int, **fixed: float | IdmParams) -> HumanParams:
        """A driver of its own: reaction time and steering delay drawn from `seed` (what is
        given in `fixed` is kept)."""
        rng = random.Random(f"human-params-{seed}")
        drawn = {"reaction_s": round(rng.uniform(*REACTION_RANGE), 3),
                 "steer_delay_s": round(rng.uniform(*STEER_DELAY_RANGE), 3)}
        return replace(HumanParams(), **{**drawn, **fixed})  # type: ignore[arg-type]


@dataclass(frozen=True, slots=True)
class Seen:
    """A car as the driver sees it: rear-axle pose and speed along its heading."""

    id: str
    x: float  # [m]
    y: float  # [m]
    yaw: float  # [rad]
    v: float  # [m/s]


@dataclass(frozen=True, slots=True)
class Leader:
    id: str  # car id, or "end" for the end of an open path
    gap: float  # [m] our front bumper to its nearest extent, along the path
    v: float  # [m/s] its speed along the path


@dataclass(frozen=True, slots=True)
class Decision:
    speed: float  # [m/s] set-point
    steer: float  # [rad] front-wheel angle, positive left
    accel: float  # [m/s²] the HDM acceleration applied
    leader: Leader | None  # what it sees now (true, before estimation errors)
    s: float  # [m] own arc length along the path


@dataclass(frozen=True, slots=True)
class _Percept:
    t: float
    gap: float  # [m] estimated, inf without a leader
    dv: float  # [m/s] estimated closing speed
    v: float  # [m/s] estimated own speed


def _ou(w: float, dt: float, tau: float, rng: random.Random) -> float:
    """One exact step of a unit-variance Ornstein–Uhlenbeck process."""
    decay = math.exp(-dt / tau)
    return w * decay + math.sqrt(1.0 - decay * decay) * rng.gauss(0.0, 1.0)


@dataclass(slots=True)
class HumanDriver:
    path: Path
    params: HumanParams = field(default_factory=HumanParams)
    seed: int = 0
    speed: float = 0.0  # [m/s] the set-point being sent
    right_of_way: RightOfWay | None = None  # who it gives way to (None: nobody)
    s: float | None = None  # [m] own arc length (the matching hint)
    rng: random.Random = field(init=False)
    idm: IdmParams = field(init=False)  # the params' IDM with the driver's own headway
    _percepts: deque[_Percept] = field(default_factory=lambda: deque(maxlen=400))
    _poses: deque[tuple[float, float, float, float]] = field(
        default_factory=lambda: deque(maxlen=400))
    _w: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])  # gap, closing, speed
    _t: float | None = None

    def __post_init__(self) -> None:
        p = self.params
        self.idm = replace(p.idm, time_headway=max(p.idm.time_headway,
                                                   p.reaction_s + p.headway_margin_s))
        self.rng = random.Random(f"human-noise-{self.seed}")
        self._w = [self.rng.gauss(0.0, 1.0) for _ in range(3)]  # stationary from the start

    def step(self, t: float, own: Seen, others: list[Seen], desired: float | None = None
             ) -> Decision:
        """Decide at time t [s] from the own car and the others as seen now; `desired`: the
        speed [m/s] it wants now, if not its IDM's v0 (a recorded person's, replayed)."""
        p = self.params
        dt = 0.0 if self._t is None else max(0.0, min(0.2, t - self._t))
        self._t = t
        proj = self.path.project(own.x, own.y, own.yaw, hint=self.s)
        self.s = proj.s
        leader = self.leader(proj.s, others)
        # perception, with errors that drift slowly
        if dt > 0.0:
            self._w = [_ou(w, dt, p.noise_tau_s, self.rng) for w in self._w]
        v_est = max(0.0, own.v) * (1.0 + p.speed_noise * self._w[2])
        if leader is None:
            gap_est, dv_est = math.inf, 0.0
        else:
            gap = max(leader.gap, 1e-3)
            gap_est = gap * math.exp(p.gap_noise * self._w[0])
            dv_est = (max(0.0, own.v) - leader.v) - gap * p.closing_noise * self._w[1]
        self._percepts.append(_Percept(t, gap_est, dv_est, v_est))
        self._poses.append((t, own.x, own.y, own.yaw))
        # decision on what was perceived T' ago, anticipated over T'
        then = self._delayed(t - p.reaction_s)
        tr = p.reaction_s
        v_lead = max(0.0, then.v - then.dv)
        gap_prog = then.gap - tr * then.dv if math.isfinite(then.gap) else math.inf
        idm = self.idm
        if desired is not None:  # IDM's free-road term needs v0 > 0: a stop is the cap below
            idm = replace(idm, v0=max(desired, DESIRED_MIN))
        a = acceleration(v_est, gap_prog, v_lead, idm)
        if self.right_of_way is not None:  # giving way: a stopped car at its hold point
            front = proj.s + p.car.length - p.car.rear_overhang
            hold = self.right_of_way.hold(own.id, front, max(0.0, own.v), others)
            if hold is not None:
                a = min(a, acceleration(v_est, hold, 0.0, idm))
        top = idm.v0 if desired is None else max(desired, 0.0)
        self.speed = max(0.0, min(top, self.speed + a * dt, v_est + p.windup))
        return Decision(self.speed, self._steer(t, v_est), a, leader, proj.s)

    def leader(self, s: float, others: list[Seen]) -> Leader | None:
        """The nearest car in the lane ahead (or the end of an open path), true values."""
        p = self.params
        path = self.path
        front = p.car.length - p.car.rear_overhang
        best: Leader | None = None
        if not path.closed:
            end_gap = path.length - s - front
            if end_gap <= p.view_range:
                best = Leader("end", end_gap, 0.0)
        off = p.car.centre_offset()
        for o in others:
            cx, cy = o.x + off * math.cos(o.yaw), o.y + off * math.sin(o.yaw)
            pr = path.project(cx, cy, None, hint=s, window=(0.3, p.view_range))
            if pr.distance > p.lane_half_width:
                continue
            ahead = path.delta(s, pr.s) if path.closed else pr.s - s
            if not 0.0 < ahead <= p.view_range:
                continue
            rel = o.yaw - pr.heading
            extent = abs(math.cos(rel)) * p.car.length / 2 + abs(math.sin(rel)) * p.car.width / 2
            gap = ahead - front - extent
            if best is None or gap < best.gap:
                best = Leader(o.id, gap, max(0.0, o.v * math.cos(rel)))
        return best

    # --- helpers --------------------------------------------------------------------
    def _delayed(self, t: float) -> _Percept:
        """What was perceived at time t, interpolated; the oldest percept before that."""
        ps = self._percepts
        if t <= ps[0].t:
            return ps[0]
        for i in range(len(ps) - 1, 0, -1):
            a, b = ps[i - 1], ps[i]
            if a.t <= t <= b.t:
                if b.t == a.t or not (math.isfinite(a.gap) and math.isfinite(b.gap)):
                    return a if t - a.t < b.t - t else b
                f = (t - a.t) / (b.t - a.t)
                return _Percept(t, a.gap + f * (b.gap - a.gap), a.dv + f * (b.dv - a.dv),
                                a.v + f * (b.v - a.v))
        return ps[-1]

    def _delayed_pose(self, t: float) -> tuple[float, float, float]:
        ps = self._poses
        if t <= ps[0][0]:
            return ps[0][1:]
        for i in range(len(ps) - 1, 0, -1):
            a, b = ps[i - 1], ps[i]
            if a[0] <= t <= b[0]:
                f = (t - a[0]) / (b[0] - a[0]) if b[0] > a[0] else 1.0
                yaw = a[3] + f * math.remainder(b[3] - a[3], math.tau)
                return a[1] + f * (b[1] - a[1]), a[2] + f * (b[2] - a[2]), yaw
        return ps[-1][1:]

    def _steer(self, t: float, v: float) -> float:
        """Pure pursuit from the pose seen `steer_delay` ago."""
        p = self.params
        x, y, yaw = self._delayed_pose(t - p.steer_delay_s)
        pr = self.path.project(x, y, yaw, hint=self.s)
        look = max(p.lookahead_min,
                   (p.lookahead_s + p.lookahead_per_delay * p.steer_delay_s) * v)
        target = self.path.pose(pr.s + look)
        dx, dy = target.x - x, target.y - y
        d = math.hypot(dx, dy)
        if d < 1e-6:
            return 0.0
        alpha = math.atan2(dy, dx) - yaw
        delta = math.atan(2.0 * p.car.wheelbase * math.sin(alpha) / d)
        return max(-p.car.max_steer, min(p.car.max_steer, delta))
