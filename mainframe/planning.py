"""Minimal feasible exit time of one CAV, the others' plans fixed (ALGORITHM.md §4).

The new CAV i drives the unconstrained energy-optimal cubic of §1; the only decision is its
travel time T. We want the smallest T in the state/control feasible set of §2 for which every
safety constraint of §3 holds.

Threshold method. At fixed local time τ, both p(τ; T) and v(τ; T) are non-increasing in T
whenever S/T ≥ v0/2 (∂v/∂T ∝ 2v0(1 − τ/T) − (S/T)(4 − 3τ/T), worst at τ = 0), which the
feasible set guarantees for T ≤ 2S/v0 — all of it when v0 ≤ 4 vmin. There a larger T puts i
further back and slower at every instant, so

    rear-end, case (A), merge-after:   hold on [T_k, ∞)     (an up-threshold)
    case (B), merge-before:            hold on (−∞, T_B]    (an upper bound)

and the optimum is the smallest candidate in {T_lb, T_k…} that satisfies everything. The sweep
starts at T_lb, moves to the largest up-threshold among the constraints violated there (each a
bracketed root of an exact slack), and repeats until nothing is violated. Beyond 2S/v0 the
premise fails, and a scan of exact checks plus bisection takes over.

Whatever the method, every constraint and limit is re-checked exactly at the chosen T before
it is returned: a plan that violates a constraint is never returned. (`verify` is the same
check written plainly on mainframe.safety; the tests hold the planner to it.)
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

from mainframe.feasibility import (
    LIMIT_TOL,
    FeasibleSet,
    Limits,
    SpeedLimit,
    feasible_set,
    limit_violation,
    stretch_violation,
)
from mainframe.safety import (
    Safety,
    cubic_argmin,
    cubic_min,
    first_negative,
    lateral_slack,
    merge_slack,
    rear_slack,
    reservation_slack,
    shifted,
)
from mainframe.trajectory import (
    Trajectory,
    cubic,
    cubic_root,
    increasing_root,
    optimal_coefficients,
    unconstrained,
)

EPS_T = 1e-9  # [s] step from a threshold to its safe side, so the exact re-check passes
T_TOL = 1e-10  # [s] bracket width at which a threshold is resolved (minimal to ≪ 1e-4 s)
SCAN_STEP = 0.005  # [s] grid step of the fallback scan (finer than any feasible gap we need)
SCAN_POINTS = 4000  # most grid points per interval; the step grows beyond that
CAR_LENGTH = 0.1  # [m] the testbed's car length (ALGORITHM.md §5)
_ROOT_ITER = 200  # safeguard on a threshold search (bisection alone needs ~45 steps)


def _check_other(traj: Trajectory, length: float) -> None:
    """Reject another vehicle's plan that is not a forward motion (p⁻¹ would be ambiguous)."""
    if not math.isfinite(traj.t0 + traj.tf + traj.a + traj.b + traj.c + traj.d + length):
        raise ValueError("traj: every number must be finite")
    if length < 0.0:
        raise ValueError(f"length: {length} m is negative")
    if traj.speed_range()[0] <= 0.0:
        raise ValueError("traj: speed is not positive on [t0, tf], so p is not increasing")


def _reached(traj: Trajectory, s: float, name: str) -> None:
    """Reject a point the other vehicle's plan never reaches (its time there is undefined)."""
    try:
        traj.time_at(s)
    except ValueError as exc:
        raise ValueError(f"{name}: {exc}") from None


@dataclass(frozen=True, slots=True)
class RearConstraint:
    """The vehicle physically ahead of i on the same lane (only the immediate one matters)."""

    traj: Trajectory
    length: float  # [m] λ_k of the vehicle ahead
    offset: float = 0.0  # [m] s on the leader's path minus s on i's path at a common point
    until: float | None = None  # [m] leader-path s where the shared lane ends (a diverge)

    def __post_init__(self) -> None:
        _check_other(self.traj, self.length)
        if not math.isfinite(self.offset):
            raise ValueError(f"offset: {self.offset} is not finite")
        if self.until is not None:
            _reached(self.traj, self.until, "until")


@dataclass(frozen=True, slots=True)
class LateralConstraint:
    """A conflict point with an already planned vehicle j: i passes after (A) or before (B).

    The paper's point is free once the first car's front reaches it; a car's body stays on
    it until its rear has passed. `clear_i`/`clear_j` are where each car's front is then (the
    point plus its length, within the zone): (A)'s window ends when j's front is at clear_j,
    and (B) needs i's front at clear_i by j's deadline. None: the point (the paper's rule).
    """

    traj: Trajectory
    p_i: float  # [m] conflict point on i's path
    p_j: float  # [m] conflict point on j's path
    clear_i: float | None = None  # [m] on i's path, ≥ p_i
    clear_j: float | None = None  # [m] on j's path, ≥ p_j

    def __post_init__(self) -> None:
        _check_other(self.traj, 0.0)
        if not self.p_i > 0.0:
            raise ValueError(f"p_i: {self.p_i} m is not positive")
        _reached(self.traj, self.p_j, "p_j")
        for name, clear, point in (("clear_i", self.clear_i, self.p_i),
                                   ("clear_j", self.clear_j, self.p_j)):
            if clear is not None and not clear >= point:
                raise ValueError(f"{name}: {clear} m is short of the conflict point {point}")
        if self.clear_j is not None:
            _reached(self.traj, self.clear_j, "clear_j")

    @property
    def clears(self) -> tuple[float, float]:
        """(clear_i, clear_j) with the defaults resolved."""
        return (self.p_i if self.clear_i is None else self.clear_i,
                self.p_j if self.clear_j is None else self.clear_j)


@dataclass(frozen=True, slots=True)
class ReservationConstraint:
    """A conflict point an uncontrolled car (a human driver) may occupy from t_from to t_to:
    i passes after it has surely gone (A) or before it can have come (B).

    The coordinator predicts the window conservatively from that car's state and limits; the
    constraint is the lateral one with j's arrival taken as t_from for (B) and t_to for (A).
    """

    p_i: float  # [m] conflict point on i's path
    t_from: float  # [s] earliest the other car can be within its safety distance of the point
    t_to: float  # [s] latest it can still be there

    def __post_init__(self) -> None:
        if not self.p_i > 0.0:
            raise ValueError(f"p_i: {self.p_i} m is not positive")
        if not (math.isfinite(self.t_from) and math.isfinite(self.t_to)
                and self.t_from <= self.t_to):
            raise ValueError(f"t_from, t_to: need finite t_from ≤ t_to, got "
                             f"{self.t_from}, {self.t_to}")


@dataclass(frozen=True, slots=True)
class MergeConstraint:
    """A merge point with j: (A) then i behind j, or (B) then j behind i, on the shared rest.

    Where paths join at a shallow angle, their cars are within a car's width of each other
    well before the point: the order's rear-end comparison then starts at the later arrival
    at `near_i`/`near_j` (where the paths come within the clearance), not at the point.
    """

    traj: Trajectory
    length: float  # [m] λ_j
    p_i: float  # [m] merge point on i's path
    p_j: float  # [m] merge point on j's path
    near_i: float | None = None  # [m] on i's path, ≤ p_i; None: p_i
    near_j: float | None = None  # [m] on j's path, ≤ p_j; None: p_j

    def __post_init__(self) -> None:
        _check_other(self.traj, self.length)
        if not self.p_i > 0.0:
            raise ValueError(f"p_i: {self.p_i} m is not positive")
        _reached(self.traj, self.p_j, "p_j")
        for name, near, point in (("near_i", self.near_i, self.p_i),
                                  ("near_j", self.near_j, self.p_j)):
            if near is not None and not 0.0 <= near <= point:
                raise ValueError(f"{name}: {near} m is not in [0, the merge point {point}]")


@dataclass(frozen=True, slots=True)
class PlanRequest:
    """Plan CAV i entering its zone at t0 with speed v0, S metres from zone exit — or, with
    s0 > 0, i already inside it, its front at s0 at t0 (ALGORITHM.md §8): the rest of the pass,
    S − s0, with the same cubic family and checks. Every position is zone-local from the entry,
    so the constraints are written as for an entry; the points i has passed (p_i ≤ s0) are not
    its constraints any more and must be left out."""

    S: float  # [m] path length inside the zone
    v0: float  # [m/s] entry speed
    t0: float  # [s] entry time, from a run-local origin (Unix seconds are too coarse a float)
    limits: Limits
    safety: Safety
    rear: tuple[RearConstraint, ...] = ()
    lateral: tuple[LateralConstraint, ...] = ()
    merge: tuple[MergeConstraint, ...] = ()
    reserved: tuple[ReservationConstraint, ...] = ()
    length: float = CAR_LENGTH  # [m] λ_i, for the vehicles that end up behind i at a merge
    s0: float = 0.0  # [m] where i's front is at t0, from the zone entry (0: it enters at t0)
    stretches: tuple[SpeedLimit, ...] = ()  # lower speed limits on stretches of i's path

    def __post_init__(self) -> None:
        if not math.isfinite(self.S + self.v0 + self.t0 + self.length + self.s0):
            raise ValueError(f"S, v0, t0, length, s0 must be finite: {self.S, self.v0, self.t0}")
        if not self.S > 0.0:
            raise ValueError(f"S: path length {self.S} m is not positive")
        if not 0.0 <= self.s0 < self.S:
            raise ValueError(f"s0: {self.s0} m is not in [0, S = {self.S} m)")
        if self.length < 0.0:
            raise ValueError(f"length: {self.length} m is negative")
        for kind, cons in (("lateral", self.lateral), ("merge", self.merge),
                           ("reserved", self.reserved)):
            for k, con in enumerate(cons):
                if con.p_i > self.S:
                    raise ValueError(f"{kind}[{k}].p_i: {con.p_i} m is beyond S = {self.S} m")
                if con.p_i <= self.s0:
                    raise ValueError(f"{kind}[{k}].p_i: {con.p_i} m is not ahead of the start "
                                     f"s0 = {self.s0} m")
        for k, lat in enumerate(self.lateral):
            if lat.clear_i is not None and lat.clear_i > self.S:
                raise ValueError(f"lateral[{k}].clear_i: {lat.clear_i} m is beyond S = "
                                 f"{self.S} m")
        for k, lim in enumerate(self.stretches):
            if lim.sb > self.S + 1e-9:
                raise ValueError(f"stretches[{k}].sb: {lim.sb} m is beyond S = {self.S} m")


@dataclass(frozen=True, slots=True)
class Plan:
    """A feasible plan and what fixed T: "umax", "vmax", "umin", "rear:<k>", "lateral:<k>:A"…"""

    trajectory: Trajectory
    binding: str

    @property
    def T(self) -> float:  # noqa: N802 — the paper's symbol
        """[s] travel time."""
        return self.trajectory.tf - self.trajectory.t0


@dataclass(frozen=True, slots=True)
class NoPlan:
    """No T satisfies everything: the caller falls back to a safe behaviour and re-plans."""

    reason: str
    binding: str


# A constraint's state at one T.
VIOLATED, HOLDS_UP, HOLDS_DOWN = 0, 1, 2  # HOLDS_UP stays true for larger T; HOLDS_DOWN may end

SlackFn = Callable[[float], tuple[float, float]]  # T ↦ (slack [m], d slack / dT [m/s])
WindowSlack = Callable[[float, float, float], tuple[float, float]]  # (T, a, b) ↦ (min, argmin τ)


def _first_true(fd: SlackFn, lo: float, hi: float, s_lo: float, d_lo: float) -> float:
    """Smallest T in (lo, hi] with slack(T) ≥ 0, for a non-decreasing slack with slack(lo) < 0.

    Newton steps on the exact slack (its T-derivative at the minimising instant, by the
    envelope theorem) inside a bracket, bisection when a step would leave it. A converged
    Newton step is certified by a probe EPS_T across it, so a poor derivative cannot stop the
    search early. Returns the bracket's feasible end plus EPS_T (capped at hi), or inf if
    slack(hi) < 0.
    """
    top, s_hi = hi, math.nan  # slack(hi) is evaluated only when a step needs it
    x, s, d, newton = lo, s_lo, d_lo, True
    for _ in range(_ROOT_ITER):
        if s_hi >= 0.0 and hi - lo <= 2.0 * EPS_T:
            break
        step = -s / d if newton and d > 0.0 else math.nan
        newton = True
        if not lo < x + step < hi:
            if s_hi != s_hi:  # NaN: not evaluated yet
                s_hi = fd(hi)[0]
                if s_hi < 0.0:
                    return math.inf
            step = 0.5 * (lo + hi) - x
        elif -T_TOL <= step <= T_TOL:  # Newton has converged: probe the other side
            step, newton = (-EPS_T if s >= 0.0 else min(EPS_T, hi - x)), False
        x += step
        s, d = fd(x)
        if s >= 0.0:
            hi, s_hi = x, s
        else:
            lo, s_lo = x, s
    return min(hi + EPS_T, top) if s_hi >= 0.0 else math.inf


class _Check:
    """One safety constraint compiled against i's fixed S, v0, t0 for fast evaluation at any T."""

    __slots__ = ("kind", "index", "v0", "rho", "dist")

    def __init__(self, kind: str, index: int, req: PlanRequest) -> None:
        self.kind, self.index = kind, index
        self.v0, self.rho, self.dist = req.v0, req.safety.rho, req.S

    @property
    def label(self) -> str:
        return f"{self.kind}:{self.index}"

    def state(self, tau_f: float, a: float, b: float) -> int:
        """VIOLATED, HOLDS_UP or HOLDS_DOWN for i's trajectory (a, b, v0, 0) on [0, tau_f]."""
        raise NotImplementedError

    def threshold(self, lo: float, hi: float) -> tuple[float, str]:
        """Smallest T in (lo, hi] where the up-part holds (inf if none), and its label suffix."""
        raise NotImplementedError

    def _up(self, slack: WindowSlack, lo: float, hi: float) -> float:
        """Smallest T in [lo, hi] with slack(T, a, b) ≥ 0, for a gap that i's lead shrinks."""
        dist, v0, rho = self.dist, self.v0, self.rho

        def fd(tau_f: float) -> tuple[float, float]:
            a, b = optimal_coefficients(dist, v0, tau_f)
            value, tau = slack(tau_f, a, b)
            # d/dT of −(p_i + ρ v_i) at the minimising τ: −(a'(τ³ + 3ρτ²) + b'(τ² + 2ρτ))
            b_t = 1.5 * (v0 * tau_f - 2.0 * dist) / (tau_f * tau_f * tau_f)
            a_t = (b / tau_f - b_t) / (3.0 * tau_f)
            return value, -(a_t * tau * tau * (tau + 3.0 * rho) + b_t * tau * (tau + 2.0 * rho))

        s_lo, d_lo = fd(lo)
        return lo if s_lo >= 0.0 else _first_true(fd, lo, hi, s_lo, d_lo)

    def _up_from_end(self, tau: float, q: float, slack: WindowSlack, lo: float, hi: float) -> float:
        """_up, trying first the usual case: the window's minimum sits at its fixed end τ ≤ lo.

        There the threshold solves p_i(τ; T) + ρ v_i(τ; T) = q, which times 2T³ is a cubic in
        T: 2(q − v0τ − ρv0)T³ + v0αT² − (v0β + Sα)T + Sβ = 0, α = 3τ² + 6ρτ, β = τ³ + 3ρτ².
        An exact check at its root + EPS_T confirms it; otherwise Newton on the exact slack
        takes over from there (the end point alone already needs T ≥ that root). Only for
        windows whose start does not move with T (rear-end, case (A)): for those the root is
        a lower bound of the threshold.
        """
        if 0.0 <= tau <= lo:
            rho, v0, dist = self.rho, self.v0, self.dist
            alpha, beta = 3.0 * tau * (tau + 2.0 * rho), tau * tau * (tau + 3.0 * rho)
            c3 = 2.0 * (q - v0 * (tau + rho))
            c2, c1, c0 = v0 * alpha, -(v0 * beta + dist * alpha), dist * beta
            if cubic(c3, c2, c1, c0, hi) < 0.0:
                return math.inf  # even the end point fails at hi
            if cubic(c3, c2, c1, c0, lo) < 0.0:
                x = min(cubic_root(c3, c2, c1, c0, lo, hi) + EPS_T, hi)
                a, b = optimal_coefficients(dist, v0, x)
                if slack(x, a, b)[0] >= 0.0:
                    return x
                lo = x
        return self._up(slack, lo, hi)


class _Rear(_Check):
    """p_k − offset − λ_k − p_i − δ_i ≥ 0 over the common window (leader in i's local time)."""

    __slots__ = ("k3", "k2", "k1", "k0", "lo", "hi", "q_end")

    def __init__(self, index: int, req: PlanRequest, con: RearConstraint) -> None:
        super().__init__("rear", index, req)
        k3, k2, k1, k0 = shifted(con.traj, req.t0)
        self.k3, self.k2, self.k1 = k3, k2, k1
        self.k0 = k0 - con.offset - con.length - req.safety.gamma - self.rho * req.v0
        self.lo = max(0.0, con.traj.t0 - req.t0)
        end = con.traj.tf if con.until is None else con.traj.time_at(con.until)
        self.hi = end - req.t0
        self.q_end = cubic(k3, k2, k1, self.k0 + self.rho * req.v0, self.hi)  # leader − margin

    def slack(self, tau_f: float, a: float, b: float) -> tuple[float, float]:
        rho = self.rho
        return cubic_argmin(
            self.k3 - a,
            self.k2 - b - 3.0 * rho * a,
            self.k1 - self.v0 - 2.0 * rho * b,
            self.k0,
            self.lo,
            min(self.hi, tau_f),
        )

    def state(self, tau_f: float, a: float, b: float) -> int:
        return HOLDS_UP if self.slack(tau_f, a, b)[0] >= 0.0 else VIOLATED

    def threshold(self, lo: float, hi: float) -> tuple[float, str]:
        return self._up_from_end(self.hi, self.q_end, self.slack, lo, hi), ""


class _Lateral(_Check):
    """Case (A) or (B) at one conflict point; (B) is tested through j's deadline t_B.

    (B) needs p_j^n − p_j − δ_j ≥ 0 on [t_j0, t_i^n]. That holds iff t_i^n ≤ t_B, the end of
    the first stretch from t_j0 on where j's slack is non-negative, i.e. iff p_i(t_B) ≥ p_i^n
    (p_i is increasing): no inverse of i's cubic per trial T. t_B depends on j alone, so it is
    computed once, when first needed. (B) also fails outright if i is not clear of the point
    when j reaches it (t_B ≤ t_j^n), which one cubic evaluation tells. With `clear_i` set, i
    must be clear of the point (its front there), not just at it.
    """

    __slots__ = ("p_i", "clear_i", "q0", "tau_jn", "tau_ja", "j", "p_j", "t0", "gamma",
                 "_tau_b")

    def __init__(
        self, kind: str, index: int, req: PlanRequest, j: Trajectory, p_i: float, p_j: float,
        clear_i: float | None = None, clear_j: float | None = None,
    ) -> None:
        self.kind, self.index, self.v0, self.dist = kind, index, req.v0, req.S
        self.rho, self.gamma = req.safety.rho, req.safety.gamma
        self.p_i, self.j, self.p_j, self.t0 = p_i, j, p_j, req.t0
        self.clear_i = p_i if clear_i is None else clear_i
        self.q0 = p_i - self.gamma - self.rho * req.v0
        self.tau_jn = j.time_at(p_j) - req.t0
        self.tau_ja = self.tau_jn if clear_j is None else j.time_at(clear_j) - req.t0
        self._tau_b = math.nan

    def slack_a(self, tau_f: float, a: float, b: float) -> tuple[float, float]:
        """Case (A): min of p_i^n − p_i − δ_i over [t_i0, j clear of the point], and where
        (+inf if vacuous)."""
        if self.tau_ja <= 0.0:
            return math.inf, 0.0  # j is past the point before i enters
        rho = self.rho
        return cubic_argmin(
            -a, -b - 3.0 * rho * a, -self.v0 - 2.0 * rho * b, self.q0, 0.0, min(self.tau_ja, tau_f)
        )

    def holds_b(self, tau_f: float, a: float, b: float) -> bool:
        """Case (B): i is clear of the point (its front at clear_i) no later than t_B."""
        v0, tau_jn = self.v0, self.tau_jn
        if tau_jn < tau_f and cubic(a, b, v0, 0.0, tau_jn) < self.clear_i:
            return False  # j is at the point before i has left it
        tau_b = self._tau_b
        if tau_b != tau_b:  # NaN: not computed yet
            j, rho = self.j, self.rho
            slack_j = (-j.a, -j.b - 3.0 * rho * j.a, -j.c - 2.0 * rho * j.b,
                       self.p_j - j.d - self.gamma - rho * j.c)  # fmt: skip
            t_jn = self.t0 + tau_jn
            tau_b = self._tau_b = j.t0 + first_negative(*slack_j, 0.0, t_jn - j.t0) - self.t0
        if tau_b >= tau_f:
            return True  # i has left the zone, so passed clear_i ≤ S, by t_B
        return tau_b >= 0.0 and cubic(a, b, v0, 0.0, tau_b) >= self.clear_i

    def state(self, tau_f: float, a: float, b: float) -> int:
        if self.slack_a(tau_f, a, b)[0] >= 0.0:
            return HOLDS_UP
        return HOLDS_DOWN if self.holds_b(tau_f, a, b) else VIOLATED

    def threshold_a(self, lo: float, hi: float) -> float:
        """Smallest T in (lo, hi] where (A) holds (inf if none); the window ends when j is
        clear of the point (τ_ja)."""
        return self._up_from_end(self.tau_ja, self.p_i - self.gamma, self.slack_a, lo, hi)

    def threshold(self, lo: float, hi: float) -> tuple[float, str]:
        return self.threshold_a(lo, hi), ":A"


class _Merge(_Lateral):
    """A merge: (A) and i behind j, or (B) and j behind i, on the shared rest of the zone.

    The shared segment starts for the pair at the later arrival at the near points (where the
    paths come within the clearance; the merge point if none); there j's positions map onto
    i's path as s − (p_j − p_i). Both parts of each order are monotone in T the same way, so
    "after" is an up-part and "before" a down-part.
    """

    __slots__ = ("k3", "k2", "k1", "rear0", "front0", "tau_jf", "near_i", "tau_jnear")

    def __init__(self, index: int, req: PlanRequest, con: MergeConstraint) -> None:
        super().__init__("merge", index, req, con.traj, con.p_i, con.p_j)
        self.near_i = con.p_i if con.near_i is None else con.near_i
        self.tau_jnear = con.traj.time_at(con.p_j if con.near_j is None else con.near_j) - req.t0
        k3, k2, k1, k0 = shifted(con.traj, req.t0)
        self.k3, self.k2, self.k1 = k3, k2, k1
        gamma, rho, shift = req.safety.gamma, self.rho, con.p_j - con.p_i
        self.rear0 = k0 - shift - con.length - gamma - rho * req.v0
        self.front0 = shift - req.length - gamma - k0 - rho * k1
        self.tau_jf = con.traj.tf - req.t0

    def _shared(self, tau_f: float, a: float, b: float) -> tuple[float, float]:
        """[start, end] of the shared-segment window in i's local time."""
        tau_in = increasing_root(a, b, self.v0, -self.near_i, tau_f)
        return max(tau_in, self.tau_jnear), min(tau_f, self.tau_jf)

    def slack_rear(self, tau_f: float, a: float, b: float) -> tuple[float, float]:
        """i behind j on the shared segment: (min, where)."""
        lo, hi = self._shared(tau_f, a, b)
        rho = self.rho
        return cubic_argmin(
            self.k3 - a,
            self.k2 - b - 3.0 * rho * a,
            self.k1 - self.v0 - 2.0 * rho * b,
            self.rear0,
            lo,
            hi,
        )

    def slack_front(self, tau_f: float, a: float, b: float) -> float:
        """j behind i on the shared segment."""
        lo, hi = self._shared(tau_f, a, b)
        rho, k3, k2 = self.rho, self.k3, self.k2
        return cubic_min(
            a - k3, b - k2 - 3.0 * rho * k3, self.v0 - self.k1 - 2.0 * rho * k2, self.front0, lo, hi
        )

    def state(self, tau_f: float, a: float, b: float) -> int:
        if self.slack_a(tau_f, a, b)[0] >= 0.0:
            return HOLDS_UP if self.slack_rear(tau_f, a, b)[0] >= 0.0 else VIOLATED
        if self.holds_b(tau_f, a, b) and self.slack_front(tau_f, a, b) >= 0.0:
            return HOLDS_DOWN
        return VIOLATED

    def threshold(self, lo: float, hi: float) -> tuple[float, str]:
        t_a = self.threshold_a(lo, hi)
        if t_a == math.inf:
            return t_a, ":A"
        t_r = self._up(self.slack_rear, t_a, hi)  # its window can empty as T grows: no shortcut
        return (t_a, ":A") if t_a >= t_r else (t_r, ":rear")


class _Reservation(_Lateral):
    """A reservation: (A) against its latest departure, (B) against its earliest arrival."""

    __slots__ = ()

    def __init__(self, index: int, req: PlanRequest, con: ReservationConstraint) -> None:
        self.kind, self.index, self.v0, self.dist = "reserved", index, req.v0, req.S
        self.rho, self.gamma = req.safety.rho, req.safety.gamma
        self.p_i, self.clear_i, self.t0 = con.p_i, con.p_i, req.t0
        self.q0 = con.p_i - self.gamma - self.rho * req.v0
        self.tau_jn = self.tau_ja = con.t_to - req.t0
        self._tau_b = con.t_from - req.t0

    def holds_b(self, tau_f: float, a: float, b: float) -> bool:
        """Case (B): i reaches p_i^n no later than the other car's earliest arrival."""
        tau_b = self._tau_b
        if tau_b >= tau_f:
            return True  # i has left the zone, so passed p_i^n ≤ S, by then
        return tau_b >= 0.0 and cubic(a, b, self.v0, 0.0, tau_b) >= self.p_i


class _Stretch(_Check):
    """A lower speed limit on a stretch: v ≤ vmax while p ∈ [sa, sb] (ALGORITHM.md §8).

    Inside the premise a larger T is slower at every position as well as every instant, so
    the limit holds on [T_k, ∞), T_k found by bisection on the exact highest speed there.
    """

    __slots__ = ("sa", "sb", "vmax")

    def __init__(self, index: int, req: PlanRequest, lim: SpeedLimit) -> None:
        super().__init__("limit", index, req)
        self.sa, self.sb, self.vmax = lim.sa, min(lim.sb, req.S), lim.vmax

    def slack(self, tau_f: float, a: float, b: float) -> float:
        """[m/s] vmax less the highest speed on the stretch. For the unconstrained cubic v is
        monotone over [0, T] (u = 6a(τ − T)), so it is at one of the stretch's ends."""
        v0 = self.v0
        ta = increasing_root(a, b, v0, -self.sa, tau_f)
        tb = increasing_root(a, b, v0, -self.sb, tau_f)
        va = (3.0 * a * ta + 2.0 * b) * ta + v0
        vb = (3.0 * a * tb + 2.0 * b) * tb + v0
        return self.vmax - max(va, vb)

    def state(self, tau_f: float, a: float, b: float) -> int:
        return HOLDS_UP if self.slack(tau_f, a, b) >= -LIMIT_TOL else VIOLATED

    def threshold(self, lo: float, hi: float) -> tuple[float, str]:
        dist, v0 = self.dist, self.v0

        def fd(tau_f: float) -> tuple[float, float]:
            return self.slack(tau_f, *optimal_coefficients(dist, v0, tau_f)), 0.0  # bisection

        s_lo, _ = fd(lo)
        return (lo if s_lo >= 0.0 else _first_true(fd, lo, hi, s_lo, 0.0)), ""


def _relative(req: PlanRequest) -> PlanRequest:
    """`req` re-based to i's start: positions along i's path less s0, so that i's plan is the
    usual one from 0 (§1); other vehicles' paths are untouched (a rear offset grows by s0)."""
    s0 = req.s0
    if s0 == 0.0:
        return req
    return replace(
        req, S=req.S - s0, s0=0.0,
        rear=tuple(replace(r, offset=r.offset + s0) for r in req.rear),
        lateral=tuple(replace(c, p_i=c.p_i - s0, clear_i=None if c.clear_i is None
                              else c.clear_i - s0) for c in req.lateral),
        merge=tuple(replace(m, p_i=m.p_i - s0, near_i=None if m.near_i is None
                            else max(m.near_i - s0, 0.0)) for m in req.merge),
        reserved=tuple(replace(r, p_i=r.p_i - s0) for r in req.reserved),
        stretches=tuple(SpeedLimit(max(lim.sa - s0, 0.0), lim.sb - s0, lim.vmax)
                        for lim in req.stretches if lim.sb > s0),
    )  # fmt: skip


def _moved(traj: Trajectory, ds: float) -> Trajectory:
    return Trajectory(traj.t0, traj.tf, traj.a, traj.b, traj.c, traj.d + ds)


def _compile(req: PlanRequest) -> list[_Check]:
    """Every safety constraint and stretch limit of the request, compiled against i."""
    checks: list[_Check] = [_Rear(k, req, con) for k, con in enumerate(req.rear)]
    checks += (
        _Lateral("lateral", k, req, lat.traj, lat.p_i, lat.p_j, lat.clear_i, lat.clear_j)
        for k, lat in enumerate(req.lateral)
    )
    checks += (_Merge(k, req, mer) for k, mer in enumerate(req.merge))
    checks += (_Reservation(k, req, res) for k, res in enumerate(req.reserved))
    checks += (_Stretch(k, req, lim) for k, lim in enumerate(req.stretches))
    return checks


def verify(req: PlanRequest, traj: Trajectory) -> str:
    """The first constraint `traj` violates as a plan for `req` ('' if none).

    The exact checks of mainframe.safety and mainframe.feasibility, written without the
    planner's thresholds, deadlines or compiled coefficients: the reference the planner is
    tested against, and what judges other solvers' plans.
    """
    if req.s0:
        req, traj = _relative(req), _moved(traj, -req.s0)
    broken = limit_violation(traj, req.limits) or stretch_violation(traj, req.stretches)
    if broken:
        return broken
    safety = req.safety
    for k, con in enumerate(req.rear):
        end = math.inf if con.until is None else con.traj.time_at(con.until)
        if rear_slack(traj, con.traj, con.length, safety, con.offset, end=end) < 0.0:
            return f"rear:{k}"
    for k, lat in enumerate(req.lateral):
        if lateral_slack(traj, lat.traj, lat.p_i, lat.p_j, safety, *lat.clears) < 0.0:
            return f"lateral:{k}"
    for k, mer in enumerate(req.merge):
        if merge_slack(traj, mer.traj, mer.p_i, mer.p_j, req.length, mer.length, safety,
                       mer.near_i, mer.near_j) < 0.0:
            return f"merge:{k}"
    for k, res in enumerate(req.reserved):
        if reservation_slack(traj, res.p_i, res.t_from, res.t_to, safety) < 0.0:
            return f"reserved:{k}"
    return ""


def _recheck(checks: list[_Check], limits: Limits, traj: Trajectory) -> str:
    """The last gate before a plan is returned: the limits and `checks`, exactly, at its T.

    The sweep stops re-testing a constraint once monotonicity says it will keep holding; the
    plan passes only if those too hold at the final T (the others were just evaluated there),
    so a failed premise cannot slip a violation through. Returns the first violated label.
    """
    broken = limit_violation(traj, limits)
    if broken:
        return broken.split(": ")[0]
    tau_f, a, b = traj.tf - traj.t0, traj.a, traj.b
    for check in checks:
        if check.state(tau_f, a, b) == VIOLATED:
            return check.label
    return ""


def _sweep(
    checks: list[_Check], dist: float, v0: float, lo: float, hi: float, binding: str
) -> tuple[float, str, bool, list[_Check]]:
    """Threshold sweep over [lo, hi], where the monotonicity premise holds.

    Returns (T, binding, True, unchecked) for the minimal feasible T, where `unchecked` are
    the constraints settled in an earlier round and so not evaluated at T itself; or
    (inf, label, False, []) naming the constraint that no T ≤ hi satisfies.
    """
    tau_f = min(lo + EPS_T, hi)
    pending, unchecked = checks, []
    while True:
        a, b = optimal_coefficients(dist, v0, tau_f)
        target, who, part = tau_f, None, ""
        still: list[_Check] = []
        settled: list[_Check] = []
        for check in pending:
            st = check.state(tau_f, a, b)
            if st == HOLDS_UP:
                settled.append(check)  # holds for every larger T too
                continue
            still.append(check)
            if st == VIOLATED:
                t, suffix = check.threshold(tau_f, hi)
                if t > target:
                    target, who, part = t, check, suffix
        if who is None:
            return tau_f, binding, True, unchecked
        if target == math.inf:
            return math.inf, who.label + part, False, []
        tau_f, binding, pending = target, who.label + part, still
        unchecked += settled


def _scan(
    checks: list[_Check], dist: float, v0: float, fs: FeasibleSet, start: float, binding: str
) -> tuple[float, str, bool]:
    """First feasible T ≥ start by a grid of exact checks refined by bisection (no premise).

    Returns (T, binding, True), or (inf, last violated label, False).
    """

    def violated(tau_f: float) -> str:
        a, b = optimal_coefficients(dist, v0, tau_f)
        for check in checks:
            if check.state(tau_f, a, b) == VIOLATED:
                return check.label
        return ""

    last = binding
    for k, (lo, hi) in enumerate(fs.intervals):
        if hi < start:
            continue
        if lo >= start:
            binding = fs.lower if k == 0 else "umin"
        lo = min(max(lo, start) + EPS_T, hi)
        n = max(1, min(SCAN_POINTS, math.ceil((hi - lo) / SCAN_STEP)))
        prev = -math.inf
        for m in range(n + 1):
            tau_f = lo + (hi - lo) * m / n
            label = violated(tau_f)
            if label:
                prev, last = tau_f, label
                continue
            if prev == -math.inf:
                return tau_f, binding, True
            bad = prev
            while tau_f - bad > T_TOL:
                mid = 0.5 * (bad + tau_f)
                if violated(mid):
                    bad = mid
                else:
                    tau_f = mid
            if tau_f + EPS_T <= hi and not violated(tau_f + EPS_T):
                tau_f += EPS_T
            return tau_f, last, True
    return math.inf, last, False


def plan(req: PlanRequest) -> Plan | NoPlan:
    """The minimal feasible travel time for `req` as a Plan, or NoPlan with reason and binding.

    Raises ValueError for a malformed request (a conflict point outside a trajectory, …).
    """
    if not req.s0:
        return _plan(req)
    found = _plan(_relative(req))
    if isinstance(found, NoPlan):
        return found
    return Plan(_moved(found.trajectory, req.s0), found.binding)


def _plan(req: PlanRequest) -> Plan | NoPlan:
    """`plan` for a request from the zone entry (s0 = 0)."""
    fs = feasible_set(req.S, req.v0, req.limits)
    if not fs.intervals:
        return NoPlan(fs.reason, fs.binding)
    checks = _compile(req)
    dist, v0 = req.S, req.v0
    first_lo, first_hi = fs.intervals[0]
    top = fs.intervals[-1][1]
    mono_hi = min(first_hi, 2.0 * dist / v0)  # the premise S/T ≥ v0/2 holds up to 2S/v0
    tau_f, binding, ok, unchecked = math.inf, fs.lower, False, checks
    if first_lo <= mono_hi:
        tau_f, binding, ok, unchecked = _sweep(checks, dist, v0, first_lo, mono_hi, fs.lower)
    if not ok and max(first_lo, mono_hi) < top:
        tau_f, binding, ok = _scan(checks, dist, v0, fs, max(first_lo, mono_hi), binding)
        unchecked = checks
    if ok:
        traj = unconstrained(dist, v0, req.t0, tau_f)
        if not _recheck(unchecked, req.limits, traj):
            return Plan(traj, binding)
        # The re-check disagrees with the thresholds: a premise failed (e.g. data in which a
        # leader exits after its follower). Scan everything without premises.
        tau_f, binding, ok = _scan(checks, dist, v0, fs, first_lo, fs.lower)
        if ok:
            traj = unconstrained(dist, v0, req.t0, tau_f)
            broken = _recheck(checks, req.limits, traj)
            if not broken:
                return Plan(traj, binding)
            return NoPlan(f"no plan passes the exact re-check (T={tau_f:.6f} s breaks {broken})",
                          broken)  # fmt: skip
    return NoPlan(
        f"{binding} cannot be met by any travel time the limits allow "
        f"(T in {_fmt_intervals(fs)} s)",
        binding,
    )


def _fmt_intervals(fs: FeasibleSet) -> str:
    return " ∪ ".join(f"[{lo:.4f}, {hi:.4f}]" for lo, hi in fs.intervals)
