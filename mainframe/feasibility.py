"""The exact state/control feasible set of the travel time T (ALGORITHM.md §2).

For the unconstrained trajectory u is linear and ends at 0, so its extreme is u(0); v is then
monotone, so its extremes are v0 and v(T). Each limit becomes a bound on T:

    u(0) ≤ umax  ⇔  T ≥ T_umax = 6S / (3v0 + √(9v0² + 12 S umax))
    v(T) ≤ vmax  ⇔  T ≥ T_vmax = 3S / (v0 + 2vmax)
    v(T) ≥ vmin  ⇔  T ≤ T_vmin = 3S / (v0 + 2vmin)
    u(0) ≥ umin  ⇔  D < 0, or T ∉ (T_u1, T_u2), D = 9v0² + 12 S umin

The lower bound is the max of the first two and the upper bound the min of the others (the
paper prints min/max the wrong way round), and the set can be two intervals.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from mainframe.trajectory import Trajectory

LIMIT_TOL = 1e-12  # [m/s] and [m/s²]: float rounding allowed when a plan is re-checked


@dataclass(frozen=True, slots=True)
class Limits:
    """State and control limits inside a control zone."""

    vmin: float  # [m/s] > 0, keeps p strictly increasing
    vmax: float  # [m/s]
    umin: float  # [m/s²] < 0
    umax: float  # [m/s²] > 0

    def __post_init__(self) -> None:
        values = (self.vmin, self.vmax, self.umin, self.umax)
        if not all(math.isfinite(x) for x in values):
            raise ValueError(f"limits must be finite: {values}")
        if not 0.0 < self.vmin <= self.vmax:
            raise ValueError(f"need 0 < vmin ≤ vmax, got vmin={self.vmin}, vmax={self.vmax}")
        if not self.umin < 0.0 < self.umax:
            raise ValueError(f"need umin < 0 < umax, got umin={self.umin}, umax={self.umax}")


@dataclass(frozen=True, slots=True)
class SpeedLimit:
    """A lower speed limit on a stretch [sa, sb] of the zone (zone-local, from the entry):
    v ≤ vmax whenever the front is on it (ALGORITHM.md §8) — a speed-reduction zone."""

    sa: float  # [m]
    sb: float  # [m]
    vmax: float  # [m/s]

    def __post_init__(self) -> None:
        if not (math.isfinite(self.sa + self.sb + self.vmax) and 0.0 <= self.sa < self.sb
                and self.vmax > 0.0):
            raise ValueError(f"speed limit: need 0 ≤ sa < sb and vmax > 0, got {self}")


@dataclass(frozen=True, slots=True)
class FeasibleSet:
    """The T for which the unconstrained trajectory meets every state/control limit.

    `intervals` are closed, ascending and disjoint. When empty, `reason` says why and
    `binding` names the limit; otherwise `lower` names what sets the first interval's start.
    """

    intervals: tuple[tuple[float, float], ...]  # [s]
    lower: str = ""  # "umax" or "vmax"
    reason: str = ""
    binding: str = ""

    def __contains__(self, tau_f: float) -> bool:
        return any(lo <= tau_f <= hi for lo, hi in self.intervals)


def feasible_set(dist: float, v0: float, limits: Limits) -> FeasibleSet:
    """The exact set of feasible travel times T over S = dist [m] from entry speed v0 [m/s]."""
    S = dist  # noqa: N806 — the formulas read as in ALGORITHM.md
    if not S > 0.0:
        return FeasibleSet((), reason=f"path length S={S} m is not positive", binding="S")
    if v0 < limits.vmin:
        return FeasibleSet(
            (), reason=f"entry speed v0={v0} m/s is below vmin={limits.vmin} m/s", binding="vmin"
        )
    if v0 > limits.vmax:
        return FeasibleSet(
            (), reason=f"entry speed v0={v0} m/s is above vmax={limits.vmax} m/s", binding="vmax"
        )
    t_umax = 6.0 * S / (3.0 * v0 + math.sqrt(9.0 * v0 * v0 + 12.0 * S * limits.umax))
    t_vmax = 3.0 * S / (v0 + 2.0 * limits.vmax)
    t_vmin = 3.0 * S / (v0 + 2.0 * limits.vmin)
    lower = "umax" if t_umax >= t_vmax else "vmax"
    t_lb = max(t_umax, t_vmax)
    disc = 9.0 * v0 * v0 + 12.0 * S * limits.umin
    if disc <= 0.0:  # u(0) ≥ umin for every T (D = 0: touches umin at one T only)
        intervals = [(t_lb, t_vmin)] if t_lb <= t_vmin else []
    else:
        root = math.sqrt(disc)
        t_u1 = 6.0 * S / (3.0 * v0 + root)
        t_u2 = 6.0 * S / (3.0 * v0 - root) if 3.0 * v0 > root else math.inf
        intervals = []
        if t_lb <= min(t_u1, t_vmin):
            intervals.append((t_lb, min(t_u1, t_vmin)))
        if max(t_u2, t_lb) <= t_vmin:
            intervals.append((max(t_u2, t_lb), t_vmin))
    if not intervals:
        return FeasibleSet(
            (),
            reason=f"no travel time meets umin={limits.umin} m/s² together with the speed limits",
            binding="umin",
        )
    return FeasibleSet(tuple(intervals), lower=lower)


def limit_violation(traj: Trajectory, limits: Limits) -> str:
    """The first state/control limit `traj` breaks on [t0, tf] ('' if none), for any cubic.

    u is linear, so its extremes are at the ends; v is quadratic: ends or vertex.
    """
    v_lo, v_hi = traj.speed_range()
    u_0, u_f = traj.acceleration(traj.t0), traj.acceleration(traj.tf)
    if v_lo < limits.vmin - LIMIT_TOL:
        return f"vmin: speed {v_lo:.6g} m/s below {limits.vmin} m/s"
    if v_hi > limits.vmax + LIMIT_TOL:
        return f"vmax: speed {v_hi:.6g} m/s above {limits.vmax} m/s"
    if min(u_0, u_f) < limits.umin - LIMIT_TOL:
        return f"umin: acceleration {min(u_0, u_f):.6g} m/s² below {limits.umin} m/s²"
    if max(u_0, u_f) > limits.umax + LIMIT_TOL:
        return f"umax: acceleration {max(u_0, u_f):.6g} m/s² above {limits.umax} m/s²"
    return ""


def stretch_speed(traj: Trajectory, sa: float, sb: float) -> float:
    """[m/s] the highest speed of `traj` while p(t) ∈ [sa, sb] (−inf if it never is), for any
    cubic with p increasing: v is quadratic in t, so the ends of that time window or v's
    vertex inside it (§8) — exact, like the safety checks."""
    lo_s, hi_s = max(sa, traj.d), min(sb, traj.position(traj.tf))
    if lo_s > hi_s:
        return -math.inf
    ta, tb = traj.time_at(lo_s), traj.time_at(hi_s)
    best = max(traj.velocity(ta), traj.velocity(tb))
    if traj.a != 0.0:
        tv = traj.t0 - traj.b / (3.0 * traj.a)
        if ta < tv < tb:
            best = max(best, traj.velocity(tv))
    return best


def stretch_violation(traj: Trajectory, stretches: tuple[SpeedLimit, ...]) -> str:
    """'limit:<k>' for the first stretch whose limit `traj` exceeds ('' if none)."""
    for k, lim in enumerate(stretches):
        if stretch_speed(traj, lim.sa, lim.sb) > lim.vmax + LIMIT_TOL:
            return f"limit:{k}"
    return ""
