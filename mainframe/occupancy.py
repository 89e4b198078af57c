"""When an uncontrolled car may occupy a conflict point: the windows coordinators reserve.

A human-driven car (or a CAV that has left its plan) is not controlled by the coordinator, so
the CAVs plan around its *possible* occupancy of each conflict point on its way, from its
current state and an envelope of what it can do:
- t_from, the earliest its front can come within its safety distance γ + ρ·vmax of the point:
  full acceleration up to vmax. This is a physical bound (the agent enforces the manual speed
  limit), so a CAV that passes before it is safe whatever the driver does next.
- t_to, the latest its rear is γ past the point, if it slows at `umin` to `v_floor` and then
  keeps going. A driver may of course stop; that is an assumption, not a bound, and the
  coordinator re-checks every held plan whenever the state is updated: a plan that passes
  after t_to and no longer does so is re-planned or yields (see `Coordinator.violations`).
Pure: times in seconds on the coordinators' run-local clock, distances zone-local.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from mainframe.planning import CAR_LENGTH
from mainframe.safety import Safety


@dataclass(frozen=True, slots=True)
class Envelope:
    """What an uncontrolled car is assumed able to do."""

    vmax: float = 0.5  # [m/s] the agent's manual speed limit: a bound
    umax: float = 0.6  # [m/s²] hardest acceleration: a bound (motor current limit)
    umin: float = -0.3  # [m/s²] how hard it is assumed to slow at worst …
    v_floor: float = 0.2  # [m/s] … and the speed it is assumed to keep (re-checked)

    def __post_init__(self) -> None:
        if not (self.vmax > 0.0 and self.umax > 0.0 and self.umin < 0.0
                and 0.0 < self.v_floor <= self.vmax):
            raise ValueError(f"envelope needs vmax, umax, v_floor > 0 > umin: {self}")


@dataclass(frozen=True, slots=True)
class Occupant:
    """An uncontrolled car's state on one zone path."""

    vehicle: str
    path: str
    s: float  # [m] zone-local s of its front bumper (negative: before the entry)
    v: float  # [m/s]
    t: float  # [s] when it was there
    length: float = CAR_LENGTH  # [m]
    since: float = 0.0  # [s] when it became uncontrolled: earlier ones have priority
    human: bool = True
    v_floor: float | None = None  # [m/s] the speed it keeps, if less than the envelope's (it
    # follows a car that may go slower)


def earliest(d: float, v: float, env: Envelope) -> float:
    """[s] the least time to cover d ≥ 0 from speed v, accelerating at umax up to vmax."""
    if d <= 0.0:
        return 0.0
    v = min(max(v, 0.0), env.vmax)
    t1 = (env.vmax - v) / env.umax
    d1 = v * t1 + 0.5 * env.umax * t1 * t1
    if d <= d1:
        return (math.sqrt(v * v + 2.0 * env.umax * d) - v) / env.umax
    return t1 + (d - d1) / env.vmax


def latest(d: float, v: float, env: Envelope) -> float:
    """[s] the time to cover d ≥ 0 from speed v slowing at umin to v_floor, then at v_floor."""
    if d <= 0.0:
        return 0.0
    v = max(v, 0.0)
    if v <= env.v_floor:
        return d / env.v_floor
    decel = -env.umin
    t1 = (v - env.v_floor) / decel
    d1 = 0.5 * (v + env.v_floor) * t1
    if d <= d1:
        return (v - math.sqrt(max(v * v - 2.0 * decel * d, 0.0))) / decel
    return t1 + (d - d1) / env.v_floor


def window(occ: Occupant, s_point: float, env: Envelope, safety: Safety
           ) -> tuple[float, float] | None:
    """(t_from, t_to) of `occ` at its zone-local `s_point`, or None once its rear has passed."""
    d_to = s_point + occ.length + safety.gamma - occ.s
    if d_to <= 0.0:
        return None
    d_from = s_point - (safety.gamma + safety.rho * env.vmax) - occ.s
    slow = env if occ.v_floor is None or occ.v_floor >= env.v_floor else replace(
        env, v_floor=occ.v_floor)
    return occ.t + earliest(d_from, occ.v, env), occ.t + latest(d_to, occ.v, slow)
