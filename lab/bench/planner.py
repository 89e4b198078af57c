"""`minicity bench planner`: per-plan compute time of the threshold planner against its peers.

Constraint sets are roundabout-like and seeded: the new CAV enters a zone of the testbed's
size (S 3.8–5.8 m, limits and safety of ALGORITHM.md §7) that already holds n planned
vehicles — its predecessor on the same lane, and others crossing (80 %) or merging into (20 %)
its path. Each other vehicle passes its conflict point between 2 s before and 2 + 1.5·n s
after the new CAV would unconstrained, so they really constrain it (`constrained_fraction`:
requests whose answer is not the unconstrained T_lb) while a gap usually exists
(`feasible_fraction`). All three solvers answer the same requests in one run:

- ours: `mainframe.planning.plan` (timed per plan, after a warm-up pass);
- scipy: SLSQP on the same problem with exact constraint slacks (`baseline_solvers`);
- lab: step T by 0.01 s and check sampled constraints (`baseline_solvers`).

T errors are peer minus ours, over the requests both answer (ours sits EPS_T = 1e-9 s on the
safe side of each threshold); `*_unsafe` counts peer plans that break a constraint by more
than UNSAFE_M under the exact checks, `*_worst_violation_m` is the largest such breach, and
`*_feasibility_disagreements` counts requests where a peer and ours differ on whether any plan
exists.

Timing. Ours runs over `--plans` requests per count; the peers over the first `--peer-plans`,
each right after ours on the same request again (`*_ours_median_us`), and `speedup_vs_*` is
the ratio of those paired medians, so a slow spell of the shared machine hits both sides
alike. Ours and scipy run each request REPEATS times and the fastest run counts, as timeit
does (other processes only ever add time; no solver keeps anything between calls); the 0.1 s
lab search runs once. The garbage collector stays on, as in the mainframe; only the
benchmark's own pre-built requests are frozen out of it (`gc.freeze`), since a mainframe
does not hold hundreds of them.
"""

from __future__ import annotations

import argparse
import gc
import math
import random
import statistics
import time
from collections.abc import Callable
from typing import Any

from lab.bench import emit
from mainframe.baseline_solvers import exact_slacks, lab_plan, scipy_plan
from mainframe.feasibility import Limits, feasible_set
from mainframe.planning import (
    LateralConstraint,
    MergeConstraint,
    NoPlan,
    Plan,
    PlanRequest,
    RearConstraint,
    plan,
    verify,
)
from mainframe.safety import Safety
from mainframe.trajectory import Trajectory, unconstrained
from minicity.arguments import Integer

COUNTS = (0, 3, 10, 30)  # constraining vehicles per request
LIMITS = Limits(vmin=0.15, vmax=0.5, umin=-0.45, umax=0.45)  # ALGORITHM.md §7
SAFETY = Safety(gamma=0.07, rho=1.0)
CAR = 0.1  # [m]
MERGE_SHARE = 0.2  # fraction of the non-rear vehicles that merge rather than cross
SPREAD = 1.5  # [s] per vehicle: how far apart the others' conflict passages are spread
UNSAFE_M = 1e-6  # [m] a peer plan violating a constraint by more than this counts as unsafe
REPEATS = 3  # runs per request for ours and scipy, the fastest counts (the lab's: one run)


def _planned(rnd: random.Random, dist: float, t0: float) -> Trajectory:
    """An energy-optimal plan as the coordinator would have stored it (pushed back a little)."""
    v0 = rnd.uniform(0.3, 0.5)
    lo, hi = feasible_set(dist, v0, LIMITS).intervals[0]
    return unconstrained(dist, v0, t0, lo + rnd.uniform(0.0, 0.25) * (hi - lo))


def _retimed(traj: Trajectory, s: float, t: float) -> Trajectory:
    """The same plan shifted in time so that it is at s at time t."""
    dt = t - traj.time_at(s)
    return Trajectory(traj.t0 + dt, traj.tf + dt, traj.a, traj.b, traj.c, traj.d)


def scenario(rnd: random.Random, n: int) -> PlanRequest:
    """A request entering at t0 = 0 with n constraining vehicles."""
    dist, v0 = rnd.uniform(3.8, 5.8), rnd.uniform(0.3, 0.5)
    nominal = unconstrained(dist, v0, 0.0, feasible_set(dist, v0, LIMITS).intervals[0][0])
    rear: list[RearConstraint] = []
    lateral: list[LateralConstraint] = []
    merge: list[MergeConstraint] = []
    if n:
        rear.append(RearConstraint(_planned(rnd, dist, -rnd.uniform(2.0, 3.5)), CAR))
    for _ in range(n - 1):
        p_i = rnd.uniform(0.35, 0.95) * dist
        merging = rnd.random() < MERGE_SHARE
        if merging:  # the two paths share the rest of the zone from the merge point on
            dist_j = dist - p_i + rnd.uniform(1.0, 4.0)
            p_j = dist_j - (dist - p_i)
        else:
            dist_j = rnd.uniform(3.8, 5.8)
            p_j = rnd.uniform(0.35, 0.95) * dist_j
        passage = nominal.time_at(p_i) + rnd.uniform(-2.0, 2.0 + SPREAD * n)
        j = _retimed(_planned(rnd, dist_j, 0.0), p_j, passage)
        if merging:
            merge.append(MergeConstraint(j, CAR, p_i, p_j))
        else:
            lateral.append(LateralConstraint(j, p_i, p_j))
    return PlanRequest(
        dist, v0, 0.0, LIMITS, SAFETY, rear=tuple(rear), lateral=tuple(lateral),
        merge=tuple(merge), length=CAR,
    )


def _time_us(fn: Callable[[], Any], repeats: int = 1) -> tuple[float, Any]:
    """[µs] the fastest of `repeats` runs of fn (others' processes only ever add time)."""
    best = math.inf
    for _ in range(repeats):
        start = time.perf_counter_ns()
        out = fn()
        best = min(best, (time.perf_counter_ns() - start) / 1e3)
    return best, out


def _percentile(xs: list[float], q: float) -> float:
    ordered = sorted(xs)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))]


def _bench_count(n: int, plans: int, peers: int, seed: int) -> dict[str, Any]:
    """Ours on `plans` requests with n constraining vehicles, the peers on the first `peers`."""
    rnd = random.Random(seed * 1000 + n)
    reqs = [scenario(rnd, n) for _ in range(plans)]
    for req in reqs:  # warm-up: caches, branch history
        plan(req)
    gc.collect()
    gc.freeze()  # the pre-built requests are no part of a mainframe's heap: keep them out of GC
    ours_us: list[float] = []
    results: list[Plan | NoPlan] = []
    for req in reqs:
        us, result = _time_us(lambda req=req: plan(req), REPEATS)
        ours_us.append(us)
        results.append(result)
    constrained = 0
    for req, result in zip(reqs, results, strict=True):
        lower = feasible_set(req.S, req.v0, req.limits).intervals[0][0]
        constrained += not isinstance(result, Plan) or result.T > lower + 1e-6
    out: dict[str, Any] = {
        "plans": plans,
        "median_us": round(statistics.median(ours_us), 1),
        "p99_us": round(_percentile(ours_us, 0.99), 1),
        "max_us": round(max(ours_us), 1),
        "feasible_fraction": round(sum(isinstance(r, Plan) for r in results) / plans, 3),
        "constrained_fraction": round(constrained / plans, 3),
        "unsafe": sum(
            bool(verify(q, r.trajectory))
            for q, r in zip(reqs, results, strict=True)
            if isinstance(r, Plan)
        ),
    }
    for name, peer, repeats in (("scipy", scipy_plan, REPEATS), ("lab", lab_plan, 1)):
        out |= _bench_peer(name, peer, repeats, reqs[:peers], results[:peers])
    gc.unfreeze()
    return out


def _bench_peer(
    name: str,
    peer: Callable[[PlanRequest], float | None],
    repeats: int,
    reqs: list[PlanRequest],
    ours: list[Plan | NoPlan],
) -> dict[str, Any]:
    """A peer's time per plan against ours, its T error, and how often it is unsafe or wrong.

    Ours is timed again on each request right before the peer, so that a slow spell of the
    shared machine hits both sides of `speedup_vs_*` alike. `*_solved_*` restrict the timing
    to the requests where both the peer and ours found a plan.
    """
    times, ours_us, errors, worst, unsafe, disagree = [], [], [], 0.0, 0, 0
    solved, ours_solved = [], []
    for req, result in zip(reqs, ours, strict=True):
        our_us, _ = _time_us(lambda req=req: plan(req), REPEATS)
        us, tau_f = _time_us(lambda req=req: peer(req), repeats)
        times.append(us)
        ours_us.append(our_us)
        if tau_f is None or not isinstance(result, Plan):
            disagree += (tau_f is None) != (not isinstance(result, Plan))
            continue
        solved.append(us)
        ours_solved.append(our_us)
        errors.append(tau_f - result.T)
        slack = min(exact_slacks(req, unconstrained(req.S, req.v0, req.t0, tau_f)), default=0.0)
        worst = min(worst, slack)
        unsafe += slack < -UNSAFE_M
    abs_errors = [abs(e) for e in errors] or [0.0]

    def ratio(theirs: list[float], mine: list[float]) -> float:
        return round(statistics.median(theirs) / statistics.median(mine), 1) if mine else math.nan

    return {
        f"{name}_plans": len(times),
        f"{name}_median_us": round(statistics.median(times), 1),
        f"{name}_ours_median_us": round(statistics.median(ours_us), 1),
        f"speedup_vs_{name}": ratio(times, ours_us),
        f"{name}_solved_median_us": round(statistics.median(solved or [math.nan]), 1),
        f"speedup_vs_{name}_solved": ratio(solved, ours_solved),
        f"{name}_T_err_max_s": max(abs_errors),
        f"{name}_T_err_median_s": statistics.median(abs_errors),
        f"{name}_T_err_min_signed_s": min(errors, default=0.0),
        f"{name}_unsafe": unsafe,
        f"{name}_worst_violation_m": max(0.0, -worst),
        f"{name}_feasibility_disagreements": disagree,
    }


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--plans", type=Integer(1), default=300, help="requests per count (ours)")
    parser.add_argument("--peer-plans", type=Integer(0), default=50,
                        help="requests per count (peers)")
    parser.add_argument("--seed", type=Integer(0), default=1, help="seed of the generated requests")


def run(args: argparse.Namespace) -> int:
    per_count = {
        str(n): _bench_count(n, args.plans, min(args.peer_plans, args.plans), args.seed)
        for n in COUNTS
    }
    ten = per_count["10"]
    emit(
        {
            "benchmark": "planner",
            "vehicles": 10,
            "median_us": ten["median_us"],
            "p99_us": ten["p99_us"],
            "scipy_median_us": ten["scipy_median_us"],
            "lab_median_us": ten["lab_median_us"],
            "speedup_vs_scipy": ten["speedup_vs_scipy"],
            "speedup_vs_scipy_solved": ten["speedup_vs_scipy_solved"],
            "speedup_vs_lab": ten["speedup_vs_lab"],
            "scipy_T_err_max_s": ten["scipy_T_err_max_s"],
            "lab_T_err_max_s": ten["lab_T_err_max_s"],
            "scipy_feasibility_disagreements": ten["scipy_feasibility_disagreements"],
            "lab_unsafe": ten["lab_unsafe"],
            "lab_worst_violation_m": ten["lab_worst_violation_m"],
            "feasible_fraction": ten["feasible_fraction"],
            "constrained_fraction": ten["constrained_fraction"],
            "per_count": per_count,
        }
    )
    return 0
