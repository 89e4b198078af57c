"""Exact safety checks between cubic trajectories (ALGORITHM.md §3): no sampling anywhere.

Every constraint is "a cubic in time stays ≥ 0 over a closed window". A cubic's minimum over
[lo, hi] is at an end or at its one local minimum (the root of the derivative where the second
derivative is positive), so each check is a handful of flops. A *slack* below is that minimum
in metres: the constraint holds iff the slack is ≥ 0, and it is +inf when the window is empty
(the constraint is vacuous). Windows always include their end points: a sampled check that
misses the end point t_j^n accepts violations of about a millimetre.

Positions are along each vehicle's own path from its zone entry; δ(t) = γ + ρ v(t).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from mainframe.trajectory import NEWTON_DONE, Trajectory, cubic, cubic_root

Coeffs = tuple[float, float, float, float]  # (c3, c2, c1, c0) of c3 τ³ + c2 τ² + c1 τ + c0
_NEWTON_STEPS = 8  # tried on first_negative's usual single descent before the careful way


@dataclass(frozen=True, slots=True)
class Safety:
    """Spacing policy δ(t) = γ + ρ v(t)."""

    gamma: float  # [m] standstill distance
    rho: float  # [s] time headway

    def __post_init__(self) -> None:
        if not (math.isfinite(self.gamma) and math.isfinite(self.rho)):
            raise ValueError(f"safety must be finite: gamma={self.gamma}, rho={self.rho}")
        if self.gamma < 0.0 or self.rho < 0.0:
            raise ValueError(f"need gamma, rho ≥ 0, got gamma={self.gamma}, rho={self.rho}")


def cubic_local_min(c3: float, c2: float, c1: float) -> float | None:
    """Where c3 x³ + c2 x² + c1 x + c0 has its local minimum (None if it has none).

    The derivative's roots are (−c2 ± √(c2² − 3c3c1)) / (3c3); the second derivative there is
    ±2√(·), so the '+' root is the minimum whatever the sign of c3. Of its two algebraically
    equal forms, the one without cancellation is used.
    """
    if c3 == 0.0:  # a parabola: its vertex, if it opens upwards
        return -c1 / (2.0 * c2) if c2 > 0.0 else None
    disc = c2 * c2 - 3.0 * c3 * c1
    if disc <= 0.0:
        return None
    root = math.sqrt(disc)
    if c2 >= 0.0:
        return -c1 / (c2 + root)
    return (root - c2) / (3.0 * c3)


def cubic_argmin(
    c3: float, c2: float, c1: float, c0: float, lo: float, hi: float
) -> tuple[float, float]:
    """(minimum, where) of the cubic over [lo, hi] — exact; (+inf, lo) if the window is empty."""
    if lo > hi:
        return math.inf, lo
    f_lo = ((c3 * lo + c2) * lo + c1) * lo + c0
    f_hi = ((c3 * hi + c2) * hi + c1) * hi + c0
    best, where = (f_lo, lo) if f_lo <= f_hi else (f_hi, hi)
    disc = c2 * c2 - 3.0 * c3 * c1  # cubic_local_min, inlined: this is the planner's hot path
    if c3 == 0.0:
        if c2 <= 0.0:
            return best, where
        x = -c1 / (2.0 * c2)
    elif disc <= 0.0:
        return best, where
    elif c2 >= 0.0:
        x = -c1 / (c2 + math.sqrt(disc))
    else:
        x = (math.sqrt(disc) - c2) / (3.0 * c3)
    if lo < x < hi:
        f_x = ((c3 * x + c2) * x + c1) * x + c0
        if f_x < best:
            return f_x, x
    return best, where


def cubic_min(c3: float, c2: float, c1: float, c0: float, lo: float, hi: float) -> float:
    """Exact minimum of the cubic over [lo, hi] (+inf if the window is empty)."""
    return cubic_argmin(c3, c2, c1, c0, lo, hi)[0]


def first_negative(c3: float, c2: float, c1: float, c0: float, lo: float, hi: float) -> float:
    """sup{x ∈ [lo, hi] : the cubic is ≥ 0 on [lo, x]} — how long it stays non-negative.

    Returns hi if it never goes negative, and lo if it starts negative (the caller decides
    whether the single point lo counts). Usually the cubic goes down through zero once:
    Newton finds that crossing, and it is the first one unless the cubic's local minimum lies
    before it and below zero. Otherwise, the cubic is monotone between its critical points, so
    the first negative value is found piece by piece and its crossing by a bracketed root.
    """
    f_lo = ((c3 * lo + c2) * lo + c1) * lo + c0
    if f_lo < 0.0:
        return lo
    f_hi = ((c3 * hi + c2) * hi + c1) * hi + c0
    if f_hi < 0.0:  # usual case, one descent: Newton, then make sure no earlier dip exists
        x = lo + (hi - lo) * f_lo / (f_lo - f_hi)
        for _ in range(_NEWTON_STEPS):
            df = (3.0 * c3 * x + 2.0 * c2) * x + c1
            if df >= 0.0:
                break
            step = (((c3 * x + c2) * x + c1) * x + c0) / df
            x -= step
            if -NEWTON_DONE <= step <= NEWTON_DONE and lo <= x <= hi:
                dip = cubic_local_min(c3, c2, c1)
                if dip is None or not lo < dip < x or cubic(c3, c2, c1, c0, dip) >= 0.0:
                    return x
                break
    start = lo
    if c3 != 0.0:
        disc = c2 * c2 - 3.0 * c3 * c1
        if disc > 0.0:
            root = math.sqrt(disc)
            x1, x2 = (-c2 - root) / (3.0 * c3), (-c2 + root) / (3.0 * c3)
            for x in (x1, x2) if x1 < x2 else (x2, x1):
                if lo < x < hi:
                    if ((c3 * x + c2) * x + c1) * x + c0 < 0.0:
                        return cubic_root(c3, c2, c1, c0, start, x)
                    start = x
    elif c2 != 0.0 and lo < -c1 / (2.0 * c2) < hi:
        x = -c1 / (2.0 * c2)
        if (c2 * x + c1) * x + c0 < 0.0:
            return cubic_root(0.0, c2, c1, c0, lo, x)
        start = x
    if f_hi < 0.0:
        return cubic_root(c3, c2, c1, c0, start, hi)
    return hi


def shifted(traj: Trajectory, origin: float) -> Coeffs:
    """traj's cubic re-expressed in τ' = t − origin (another vehicle's local time)."""
    dt = origin - traj.t0
    a, b, c = traj.a, traj.b, traj.c
    return (a, 3.0 * a * dt + b, (3.0 * a * dt + 2.0 * b) * dt + c, cubic(a, b, c, traj.d, dt))


def gap_coeffs(lead: Coeffs, follow: Coeffs, margin: float, rho: float) -> Coeffs:
    """lead(τ) − follow(τ) − margin − ρ·follow'(τ): the spacing slack of follow behind lead."""
    f3, f2, f1, f0 = follow
    return (
        lead[0] - f3,
        lead[1] - f2 - 3.0 * rho * f3,
        lead[2] - f1 - 2.0 * rho * f2,
        lead[3] - f0 - margin - rho * f1,
    )


def _own(traj: Trajectory) -> Coeffs:
    return (traj.a, traj.b, traj.c, traj.d)


def rear_slack(
    follower: Trajectory,
    leader: Trajectory,
    length: float,
    safety: Safety,
    offset: float = 0.0,
    start: float = -math.inf,
    end: float = math.inf,
) -> float:
    """min of p_k − offset − λ_k − p_i − δ_i over the two plans' common time within [start, end].

    `offset` maps the leader's path coordinate onto the follower's (merges); `start`/`end`
    [s] cut the window to where the two share a lane (a merge's shared part, a diverge's).
    """
    lo = max(follower.t0, leader.t0, start) - follower.t0
    hi = min(follower.tf, leader.tf, end) - follower.t0
    g = gap_coeffs(
        shifted(leader, follower.t0), _own(follower), offset + length + safety.gamma, safety.rho
    )
    return cubic_min(*g, lo, hi)


def lateral_a_slack(i: Trajectory, p_i: float, t_jn: float, safety: Safety) -> float:
    """Case (A), i passes after j: min of p_i^n − p_i − δ_i over [t_i0, t_j^n] (within i's plan)."""
    hi = min(t_jn, i.tf) - i.t0
    g = (
        -i.a,
        -i.b - 3.0 * safety.rho * i.a,
        -i.c - 2.0 * safety.rho * i.b,
        p_i - i.d - safety.gamma - safety.rho * i.c,
    )
    return cubic_min(*g, 0.0, hi) if t_jn > i.t0 else math.inf


def lateral_b_slack(j: Trajectory, p_j: float, t_in: float, safety: Safety) -> float:
    """Case (B), i passes before j: min of p_j^n − p_j − δ_j over [t_j0, t_i^n] within j's plan."""
    return lateral_a_slack(j, p_j, t_in, safety)


def lateral_slack(i: Trajectory, j: Trajectory, p_i: float, p_j: float, safety: Safety,
                  clear_i: float | None = None, clear_j: float | None = None) -> float:
    """A slack that is ≥ 0 iff lateral safety holds at the conflict point: case (A) or (B).

    A car is past the point when its front is at its `clear` (None: at the point, the
    paper's rule): (A) holds until j is past, (B) until i is. It is A's slack when A holds
    (B's inverse is then not needed), else max(A, B).
    """
    a = lateral_a_slack(i, p_i, j.time_at(p_j if clear_j is None else clear_j), safety)
    if a >= 0.0:
        return a
    return max(a, lateral_b_slack(j, p_j, i.time_at(p_i if clear_i is None else clear_i),
                                  safety))


def reservation_slack(i: Trajectory, p_i: float, t_from: float, t_to: float,
                      safety: Safety) -> float:
    """≥ 0 iff i keeps clear of a point another car may occupy from t_from to t_to.

    (A) i stays δ_i short of it until t_to; (B) i reaches it by t_from [s]: the lateral
    constraint with the uncontrolled car's earliest arrival for (B) and latest departure for
    (A), so whichever it does, i is safe.
    """
    a = lateral_a_slack(i, p_i, t_to, safety)
    if a >= 0.0:
        return a
    return max(a, t_from - i.time_at(p_i))


def merge_slack(
    i: Trajectory,
    j: Trajectory,
    p_i: float,
    p_j: float,
    length_i: float,
    length_j: float,
    safety: Safety,
    near_i: float | None = None,
    near_j: float | None = None,
) -> float:
    """A slack that is ≥ 0 iff the merge is safe in one of the two orders (after's if it holds).

    after: case (A) at the merge point, then i behind j on the shared segment.
    before: case (B) at the merge point, then j behind i on the shared segment.
    On the shared segment (from the later arrival at the near points on, where the paths come
    within the clearance; the merge point without them) positions are compared in shifted
    coordinates: a point at s on j's path is at s − (p_j − p_i) on i's.
    """
    t_in, t_jn = i.time_at(p_i), j.time_at(p_j)
    start = max(i.time_at(p_i if near_i is None else near_i),
                j.time_at(p_j if near_j is None else near_j))
    after = min(
        lateral_a_slack(i, p_i, t_jn, safety),
        rear_slack(i, j, length_j, safety, offset=p_j - p_i, start=start),
    )
    if after >= 0.0:
        return after
    before = min(
        lateral_b_slack(j, p_j, t_in, safety),
        rear_slack(j, i, length_i, safety, offset=p_i - p_j, start=start),
    )
    return max(after, before)
