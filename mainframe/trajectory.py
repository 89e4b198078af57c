"""Cubic time trajectories and the unconstrained energy-optimal one (ALGORITHM.md §1).

A CAV's plan through a control zone is p(τ) = aτ³ + bτ² + cτ + d with τ = t − t0, valid on
[t0, tf]; p is the arc length along the CAV's own path from its zone entry. Minimising
½∫u² with p(0)=0, v(0)=v0, p(T)=S, u(T)=0 gives

    d = 0,  c = v0,  b = 3(S − v0 T) / (2 T²),  a = −b / (3T).

Also here: the root of a cubic inside a sign-changing bracket, which the inverse p⁻¹(s), the
safety checks and the planner's thresholds all reduce to.
"""

from __future__ import annotations

from dataclasses import dataclass

ROOT_TOL = 1e-13  # [s] or [m]: bracket width at which a bisected cubic root is found
NEWTON_DONE = 1e-8  # [s] or [m]: a Newton step this small lands within ~1e-16 of the root
RANGE_TOL = 1e-9  # [m] rounding allowed when inverting at a trajectory's end points
_MAX_ITER = 100  # safeguard: a bisection halves a 1e4 s bracket below 1e-13 s in ~57 steps
_FAST_NEWTON = 8  # unguarded Newton steps tried before the bracketed root


def cubic(c3: float, c2: float, c1: float, c0: float, x: float) -> float:
    """c3 x³ + c2 x² + c1 x + c0 by Horner's rule."""
    return ((c3 * x + c2) * x + c1) * x + c0


def cubic_root(c3: float, c2: float, c1: float, c0: float, lo: float, hi: float) -> float:
    """A root of the cubic in [lo, hi], where its values at the ends differ in sign (or are 0).

    Newton steps safeguarded by bisection (Numerical Recipes' rtsafe), started from the secant
    through the ends: quadratic convergence on the smooth, nearly linear pieces we solve,
    never leaving the bracket. A Newton step below NEWTON_DONE leaves an error of order
    (f''/f')·step² — far below ROOT_TOL for our cubics — so it ends the iteration.
    """
    f_lo = cubic(c3, c2, c1, c0, lo)
    if f_lo == 0.0:
        return lo
    f_hi = cubic(c3, c2, c1, c0, hi)
    if f_hi == 0.0:
        return hi
    if (f_lo > 0.0) == (f_hi > 0.0):
        raise ValueError(f"no sign change of the cubic on [{lo}, {hi}]")
    if f_lo > 0.0:  # orient so that f(lo) < 0 < f(hi); lo may then be the larger end
        lo, hi = hi, lo
    x = lo + (hi - lo) * f_lo / (f_lo - f_hi)
    d3, d2 = 3.0 * c3, 2.0 * c2
    for _ in range(_MAX_ITER):
        f = ((c3 * x + c2) * x + c1) * x + c0
        if f < 0.0:
            lo = x
        elif f > 0.0:
            hi = x
        else:
            return x
        df = (d3 * x + d2) * x + c1
        if df != 0.0:
            x_new = x - f / df
            if (x_new - lo) * (x_new - hi) < 0.0:  # strictly inside the bracket
                if -NEWTON_DONE <= x_new - x <= NEWTON_DONE:
                    return x_new
                x = x_new
                continue
        x = 0.5 * (lo + hi)
        if -ROOT_TOL <= hi - lo <= ROOT_TOL:
            return x
    return x


def increasing_root(c3: float, c2: float, c1: float, c0: float, tau_f: float) -> float:
    """The root in [0, tau_f] of a cubic increasing there from ≤ 0 to ≥ 0: p⁻¹ of a plan.

    Plain Newton from the secant through the ends (p is nearly linear), which needs no
    bracket bookkeeping; the bracketed cubic_root takes over if it ever strays.
    """
    f_end = ((c3 * tau_f + c2) * tau_f + c1) * tau_f + c0
    if c0 >= 0.0:
        return 0.0
    if f_end <= 0.0:
        return tau_f
    x = tau_f * c0 / (c0 - f_end)
    for _ in range(_FAST_NEWTON):
        df = (3.0 * c3 * x + 2.0 * c2) * x + c1
        if df <= 0.0:
            break
        step = (((c3 * x + c2) * x + c1) * x + c0) / df
        x -= step
        if -NEWTON_DONE <= step <= NEWTON_DONE and 0.0 <= x <= tau_f:
            return x
    return cubic_root(c3, c2, c1, c0, 0.0, tau_f)


def optimal_coefficients(dist: float, v0: float, tau_f: float) -> tuple[float, float]:
    """(a, b) of the energy-optimal trajectory over S = dist in T = tau_f (c = v0, d = 0)."""
    b = 1.5 * (dist - v0 * tau_f) / (tau_f * tau_f)
    return -b / (3.0 * tau_f), b


@dataclass(frozen=True, slots=True)
class Trajectory:
    """One planned passage: p(t) = a τ³ + b τ² + c τ + d, τ = t − t0, valid on [t0, tf]."""

    t0: float  # [s] zone entry time
    tf: float  # [s] zone exit time
    a: float  # [m/s³]
    b: float  # [m/s²]
    c: float  # [m/s]
    d: float  # [m]

    def __post_init__(self) -> None:
        if not self.tf > self.t0:
            raise ValueError(f"tf ({self.tf}) must be after t0 ({self.t0})")

    @property
    def T(self) -> float:  # noqa: N802 — the paper's symbol for the travel time
        """[s] travel time through the zone."""
        return self.tf - self.t0

    def position(self, t: float) -> float:
        """[m] p(t) along the path from the zone entry."""
        return cubic(self.a, self.b, self.c, self.d, t - self.t0)

    def velocity(self, t: float) -> float:
        """[m/s] v(t) = ṗ(t)."""
        tau = t - self.t0
        return (3.0 * self.a * tau + 2.0 * self.b) * tau + self.c

    def acceleration(self, t: float) -> float:
        """[m/s²] u(t) = v̇(t)."""
        return 6.0 * self.a * (t - self.t0) + 2.0 * self.b

    def time_at(self, s: float) -> float:
        """[s] p⁻¹(s): when the vehicle is at s, for s between p(t0) and p(tf).

        p is strictly increasing on [t0, tf] for every plan we accept (v ≥ vmin > 0), so the
        bracketed root is the unique one.
        """
        tau_f = self.tf - self.t0
        c0 = self.d - s
        f_end = cubic(self.a, self.b, self.c, c0, tau_f)
        if c0 > RANGE_TOL or f_end < -RANGE_TOL:
            raise ValueError(
                f"s = {s} m is outside this trajectory's range [{self.d}, {self.d - c0 + f_end}] m"
            )
        return self.t0 + increasing_root(self.a, self.b, self.c, c0, tau_f)

    def speed_range(self) -> tuple[float, float]:
        """[m/s] (lowest, highest) speed on [t0, tf]: v is quadratic, so ends or vertex."""
        tau_f = self.tf - self.t0
        speeds = [self.c, self.velocity(self.tf)]
        if self.a != 0.0 and 0.0 < -self.b / (3.0 * self.a) < tau_f:
            speeds.append(self.velocity(self.t0 - self.b / (3.0 * self.a)))
        return min(speeds), max(speeds)


def unconstrained(dist: float, v0: float, t0: float, tau_f: float) -> Trajectory:
    """The energy-optimal trajectory over S = dist [m] in T = tau_f [s] from speed v0 (§1)."""
    a, b = optimal_coefficients(dist, v0, tau_f)
    return Trajectory(t0, t0 + tau_f, a, b, v0, 0.0)
