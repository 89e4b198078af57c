"""Intelligent Driver Model (Treiber, Hennecke, Helbing, PRE 62:1805, 2000) for cruising.

    v̇ = a [1 − (v/v0)^δ − (s*/s)²],   s* = s0 + max(0, v T + v Δv / (2 √(a b)))

s is the net gap to the leader (its rear minus our front), Δv = v − v_lead. CAVs drive it
outside control zones; the baselines also use it to stop at a line (a virtual stopped
leader). The testbed values are full-scale times at 1:25 lengths (ALGORITHM.md §5). Pure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class IdmParams:
    v0: float = 0.5  # [m/s] desired speed (city-wide limit; 0.3 outside corridor zones)
    time_headway: float = 1.0  # [s] T
    s0: float = 0.07  # [m] gap kept at standstill
    delta: float = 4.0  # [-] how sharply acceleration falls off towards v0
    a: float = 0.45  # [m/s²] maximum acceleration
    b: float = 0.45  # [m/s²] comfortable deceleration
    length: float = 0.1  # [m] car length, for callers that turn positions into gaps
    brake_max: float = 2.0  # [m/s²] hardest braking returned (IDM's own term is unbounded)

    def __post_init__(self) -> None:
        for name in ("v0", "time_headway", "delta", "a", "b", "brake_max"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"IdmParams.{name} must be positive")
        if self.s0 < 0.0:
            raise ValueError("IdmParams.s0 must not be negative")


TESTBED = IdmParams()  # ALGORITHM.md §5, city-wide limit 0.5 m/s
CORRIDOR_CRUISE = IdmParams(v0=0.3)  # outside control zones when coordinating the corridor


def desired_gap(v: float, dv: float, p: IdmParams = TESTBED) -> float:
    """s*: the gap IDM wants at speed v closing on its leader at dv [m]."""
    return p.s0 + max(0.0, v * p.time_headway + v * dv / (2.0 * math.sqrt(p.a * p.b)))


def acceleration(v: float, gap: float = math.inf, v_lead: float = 0.0,
                 p: IdmParams = TESTBED) -> float:
    """IDM acceleration [m/s²]; `gap` = inf means no leader (free road).

    Safe at the edges: the result lies in [−brake_max, a]; a gap of zero or less brakes as
    hard as allowed; at standstill it never asks to reverse (0 instead of braking).
    """
    v = max(v, 0.0)
    acc = p.a * (1.0 - (v / p.v0) ** p.delta)
    if gap != math.inf:
        s_star = desired_gap(v, v - v_lead, p)
        if gap <= 1e-3 * s_star:  # includes gap ≤ 0; (s*/s)² would only overflow
            acc = -p.brake_max
        else:
            acc -= p.a * (s_star / gap) ** 2
    acc = max(acc, -p.brake_max)
    if v == 0.0 and acc < 0.0:
        return 0.0
    return acc


def equilibrium_gap(v: float, p: IdmParams = TESTBED) -> float:
    """Gap [m] at which a car following a leader at its own speed v keeps that speed."""
    if v >= p.v0:
        return math.inf
    return (p.s0 + v * p.time_headway) / math.sqrt(1.0 - (v / p.v0) ** p.delta)
