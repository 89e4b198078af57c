"""Two peers of the threshold planner, for `minicity bench planner` only.

- `scipy_plan`: a generic NLP solver on the same problem — SLSQP minimising T subject to the
  state/control bounds and the exact slack of every safety constraint (max of the two cases
  for the disjunctive ones), started at the lower bound T_lb.
- `lab_plan`: the lab's public search — step T up from T_lb by 0.01 s and accept the first T
  whose constraints hold at samples every 0.01 s (the window end points not included, as in
  the lab's code). It overshoots by up to 0.01 s and can accept millimetre violations.

Both return the travel time T [s] they settle on, or None when they find no plan.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import minimize

from mainframe.feasibility import feasible_set
from mainframe.planning import PlanRequest, RearConstraint
from mainframe.safety import lateral_slack, merge_slack, rear_slack
from mainframe.trajectory import Trajectory, unconstrained

LAB_STEP = 0.01  # [s] the lab's step of T and of the constraint samples
SLACK_CAP = 10.0  # [m] vacuous constraints (+inf slack) are capped so finite differences work


def _end(con: RearConstraint) -> float:
    """[s] when the leader leaves the shared lane (its exit if the lane is shared to the end)."""
    return con.traj.tf if con.until is None else con.traj.time_at(con.until)


def exact_slacks(req: PlanRequest, traj: Trajectory) -> list[float]:
    """Exact slack of every safety constraint [m] (≥ 0 where it holds), capped at SLACK_CAP."""
    sf = req.safety
    out = [rear_slack(traj, c.traj, c.length, sf, c.offset, end=_end(c)) for c in req.rear]
    out += [lateral_slack(traj, c.traj, c.p_i, c.p_j, sf, *c.clears) for c in req.lateral]
    out += [merge_slack(traj, c.traj, c.p_i, c.p_j, req.length, c.length, sf, c.near_i,
                        c.near_j) for c in req.merge]
    return [min(x, SLACK_CAP) for x in out]


def scipy_plan(req: PlanRequest) -> float | None:
    """SLSQP on min T s.t. u(0) ∈ [umin, umax], v(T) ∈ [vmin, vmax], every slack ≥ 0."""
    fs = feasible_set(req.S, req.v0, req.limits)
    if not fs.intervals:
        return None
    lim, dist, v0 = req.limits, req.S, req.v0
    t_lb, t_ub = fs.intervals[0][0], fs.intervals[-1][1]

    def constraints(x: np.ndarray) -> np.ndarray:
        tau_f = float(x[0])
        traj = unconstrained(dist, v0, req.t0, tau_f)
        u0, v_f = 2.0 * traj.b, dist * 1.5 / tau_f - 0.5 * v0
        state = [u0 - lim.umin, lim.umax - u0, v_f - lim.vmin, lim.vmax - v_f]
        return np.array(state + exact_slacks(req, traj))

    result = minimize(
        lambda x: float(x[0]),
        np.array([t_lb]),
        jac=lambda x: np.array([1.0]),
        method="SLSQP",
        bounds=[(t_lb, t_ub)],
        constraints=[{"type": "ineq", "fun": constraints}],
        options={"ftol": 1e-10, "maxiter": 200},
    )
    if not result.success or float(np.min(constraints(result.x))) < -1e-6:
        return None
    return float(result.x[0])


def _sampled_ok(req: PlanRequest, traj: Trajectory) -> bool:
    """The lab's check: every constraint at samples every LAB_STEP, end points excluded."""
    g, rho = req.safety.gamma, req.safety.rho

    def pos(tr: Trajectory, t: np.ndarray) -> np.ndarray:
        tau = t - tr.t0
        return ((tr.a * tau + tr.b) * tau + tr.c) * tau + tr.d

    def vel(tr: Trajectory, t: np.ndarray) -> np.ndarray:
        tau = t - tr.t0
        return (3.0 * tr.a * tau + 2.0 * tr.b) * tau + tr.c

    def when(tr: Trajectory, s: float) -> float:
        t = np.arange(tr.t0, tr.tf, LAB_STEP)
        return float(t[np.searchsorted(pos(tr, t), s)]) if pos(tr, t)[-1] >= s else tr.tf

    def before(tr: Trajectory, s_n: float, t_end: float) -> bool:
        t = np.arange(tr.t0, min(t_end, tr.tf), LAB_STEP)
        return bool(np.all(s_n - pos(tr, t) >= g + rho * vel(tr, t)))

    def behind(
        fol: Trajectory, lead: Trajectory, lam: float, off: float, start: float, end: float
    ) -> bool:
        t = np.arange(max(fol.t0, lead.t0, start), min(fol.tf, lead.tf, end), LAB_STEP)
        return bool(np.all(pos(lead, t) - off - lam - pos(fol, t) >= g + rho * vel(fol, t)))

    for c in req.rear:
        if not behind(traj, c.traj, c.length, c.offset, -math.inf, _end(c)):
            return False
    for c in req.lateral:
        clear_i, clear_j = c.clears
        t_in, t_jn = when(traj, clear_i), when(c.traj, clear_j)
        if not (before(traj, c.p_i, t_jn) or before(c.traj, c.p_j, t_in)):
            return False
    for c in req.merge:
        t_in, t_jn = when(traj, c.p_i), when(c.traj, c.p_j)
        start = max(t_in, t_jn)
        after = before(traj, c.p_i, t_jn) and behind(
            traj, c.traj, c.length, c.p_j - c.p_i, start, math.inf
        )
        first = before(c.traj, c.p_j, t_in) and behind(
            c.traj, traj, req.length, c.p_i - c.p_j, start, math.inf
        )
        if not (after or first):
            return False
    return True


def lab_plan(req: PlanRequest) -> float | None:
    """Step T up by LAB_STEP from T_lb until the sampled constraints hold."""
    fs = feasible_set(req.S, req.v0, req.limits)
    for lo, hi in fs.intervals:
        for k in range(int((hi - lo) / LAB_STEP) + 1):
            tau_f = lo + k * LAB_STEP
            if _sampled_ok(req, unconstrained(req.S, req.v0, req.t0, tau_f)):
                return tau_f
    return None
