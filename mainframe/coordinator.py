"""One coordinator per control zone: first-come-first-served planning against stored plans.

The coordinator is the zone's memory (the paper's road-side unit). A CAV entering the zone
asks for a plan; the coordinator turns the zone's geometry and the plans it holds into the
constraints of that request, plans it with `mainframe.planning.plan`, stores the result, and
forgets it when the CAV exits. Which constraints a new CAV i on path P gets:

- rear-end with the immediate predecessor on P (the nearest held plan in front of it at t0:
  FCFS, one lane);
- each crossing of P with a path Q: a lateral constraint with every CAV held on Q;
- each merge of Q into P: a merge constraint (lateral at the merge point, then rear-end on
  the shared rest, in whichever order) with every CAV held on Q;
- each diverge of P and Q: rear-end until the split with the last CAV on Q, if it entered
  after P's predecessor (earlier ones are ahead of that predecessor: transitivity) — unless P
  and Q merged earlier in the zone, where the merge constraint has already ordered them.

A CAV that holds a plan and asks again (its answer was lost, or its state changed) gets: the
same answer for the same query; a new plan in place of the old when nobody has planned since
(no other plan was made against the old one; if no new plan exists, the old one stays held);
otherwise a refusal naming the vehicle that planned against its plan (binding `held:<id>`),
for replacing it could break that vehicle's plan.

A CAV already inside the zone (`PlanQuery.s0` > 0: its front's place at t0) is planned for
the rest of its pass (ALGORITHM.md §8): the points it has passed are left out, a merge either
car is past is lane order on the shared rest, and a plan that would close on a held plan
behind it in its lane — one made against its occupancy — is refused (`front:<id>`).

A CAV that got no plan falls back to a safe behaviour outside the coordinator's knowledge, so
until it exits (or gets a plan) it blocks its path: later CAVs on that path get no plan
either, rather than one that ignores the car ahead of them.

Uncontrolled cars (human drivers; CAVs that left their plan) are *occupants*: the shell
updates their state (`occupy`) and every plan keeps clear of the windows in which they may
hold a conflict point (`mainframe.occupancy`): at a crossing, pass before or after; behind an
occupant in the same lane (its path, or one it shares until a diverge), only after, at every
conflict point and the exit; at a merge with an occupant, either before it at the merge
point, or after it there and at every point of the shared rest — the two are planned
separately and the shorter plan kept. Plans keep `margin_s` more after each latest departure
than `violations` demands, so an occupant a little slower than assumed breaks nothing; one
slower than that breaks the plans passing after it. Humans have priority: `violations` names
the held plans an update has broken, for the shell to re-plan or stop.

Pure and in-process; queries and answers are flat dataclasses of strings, floats and bools
so a Zenoh queryable can carry them as they are.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, replace

from mainframe.feasibility import Limits, SpeedLimit
from mainframe.occupancy import Envelope, Occupant, window
from mainframe.planning import (
    CAR_LENGTH,
    LateralConstraint,
    MergeConstraint,
    NoPlan,
    Plan,
    PlanRequest,
    RearConstraint,
    ReservationConstraint,
    plan,
)
from mainframe.safety import Safety, rear_slack, reservation_slack
from mainframe.trajectory import Trajectory
from mainframe.zone import Conflict, Zone


@dataclass(frozen=True, slots=True)
class PlanQuery:
    """A CAV asking for a plan: entering its zone at t0, or (s0 > 0) already inside it, its
    front s0 past the entry at t0 — the rest of its pass from the state it will have then."""

    vehicle: str
    path: str
    t0: float  # [s] zone entry time (or the plan's start), from a run-local origin
    v0: float  # [m/s] entry speed (or speed at t0)
    length: float = CAR_LENGTH  # [m]
    s0: float = 0.0  # [m] front bumper from the zone entry at t0
    seen: tuple[float, float] | None = None  # (t [s], front s [m]) where it is now: which
    # uncontrolled cars are ahead of it in its lane (None: from t0 back at v0)
    vmax: float | None = None  # [m/s] the car's own top speed, if below the zone's


@dataclass(frozen=True, slots=True)
class PlanAnswer:
    """The coordinator's answer: a plan p(τ) = aτ³ + bτ² + cτ + d on [t0, tf], or why not.

    When `feasible` is false, tf and the coefficients are 0 and `reason` says why; `binding`
    names what fixed T (or ruled every T out), e.g. "lateral:car7@n2:A" or "vmax".
    """

    vehicle: str
    path: str
    feasible: bool
    t0: float  # [s]
    tf: float  # [s]
    a: float  # [m/s³]
    b: float  # [m/s²]
    c: float  # [m/s]
    d: float  # [m]
    binding: str
    reason: str = ""


@dataclass(frozen=True, slots=True)
class StoredPlan:
    """A plan the coordinator holds until its CAV exits."""

    vehicle: str
    path: str
    length: float  # [m]
    trajectory: Trajectory


class Coordinator:
    """FCFS planning for one zone; `plan` one query at a time or `plan_all` a batch.

    Times are float seconds from a run-local origin (e.g. the scenario start), never Unix
    seconds: at 1.7e9 s a float resolves only 0.24 µs, coarser than the planner's 1 ns step
    to the safe side of each threshold. The shell converts the messages' Unix nanoseconds.
    """

    def __init__(self, zone: Zone, limits: Limits, safety: Safety,
                 envelope: Envelope | None = None, margin_s: float = 0.5) -> None:
        self.zone = zone
        self.limits = limits
        self.safety = safety
        self.envelope = envelope or Envelope()
        self._held: dict[str, StoredPlan] = {}  # insertion order = planning order
        self._answered: dict[str, tuple[PlanQuery, PlanAnswer]] = {}  # of the plans held
        self._unplanned: dict[str, PlanQuery] = {}  # refused, still in the zone
        self._occupants: dict[str, Occupant] = {}
        self.margin_s = margin_s
        self._stretches = {pid: tuple(SpeedLimit(*x) for x in zp.speed_limits)
                           for pid, zp in zone.paths.items()}  # lower limits, per path

    @property
    def held(self) -> tuple[StoredPlan, ...]:
        """The plans held, in planning order."""
        return tuple(self._held.values())

    def plan_all(self, queries: Iterable[PlanQuery]) -> list[PlanAnswer]:
        """Plan a batch first-come-first-served: by entry time, ties by vehicle id."""
        return [self.plan(q) for q in sorted(queries, key=lambda q: (q.t0, q.vehicle))]

    def plan(self, query: PlanQuery) -> PlanAnswer:
        """Plan `query` against every plan held and hold the result if there is one; a vehicle
        that already holds a plan asks again under the rule in the module's docstring.

        Raises ValueError for an unknown path, or a query that entered before a CAV already
        planned on its lane (that would break FCFS).
        """
        held = self._held.get(query.vehicle)
        if held is None:
            return self._plan_new(query)
        asked, answered = self._answered[query.vehicle]
        if asked == query:
            return answered
        later = list(self._held)[-1]
        if later != query.vehicle:
            return PlanAnswer(
                query.vehicle, query.path, False, query.t0, 0.0, 0.0, 0.0, 0.0, 0.0,
                f"held:{later}", f"{query.vehicle} holds a plan in zone {self.zone.id} that "
                f"{later} has planned against; it keeps that plan until it exits",
            )  # fmt: skip
        del self._held[query.vehicle]
        try:
            answer = self._plan_new(query)
        finally:
            if query.vehicle not in self._held:  # no new plan: the old one stays
                self._unplanned.pop(query.vehicle, None)
                self._held[query.vehicle] = held
        return answer

    def _plan_new(self, query: PlanQuery) -> PlanAnswer:
        requests = self.requests(query)
        blocker = next(
            (q.vehicle for q in self._unplanned.values()
             if q.path == query.path and q.vehicle != query.vehicle and q.t0 <= query.t0),
            None,
        ) if not query.s0 else None  # fmt: skip — the unplanned wait before the entry: behind
        if blocker is not None:
            return self._refuse(query, f"rear:{blocker}", f"{blocker} is ahead without a plan")
        results = [(plan(request), names) for request, names in requests]
        found = [(r, n) for r, n in results if isinstance(r, Plan)]
        result, names = min(found, key=lambda rn: rn[0].T) if found else results[0]
        binding = _rename(result.binding, names)
        if isinstance(result, NoPlan):
            return self._refuse(query, binding, result.reason.replace(result.binding, binding))
        traj = result.trajectory
        closing = self._closes_on(query, traj)
        if closing:
            return self._refuse(query, f"front:{closing}", f"the plan would close on {closing}, "
                                "which planned behind it")
        self._unplanned.pop(query.vehicle, None)
        self._occupants.pop(query.vehicle, None)  # under control again
        self._held[query.vehicle] = StoredPlan(query.vehicle, query.path, query.length, traj)
        answer = PlanAnswer(
            query.vehicle, query.path, True, traj.t0, traj.tf, traj.a, traj.b, traj.c, traj.d,
            binding,
        )  # fmt: skip
        self._answered[query.vehicle] = (query, answer)
        return answer

    def _refuse(self, query: PlanQuery, binding: str, reason: str) -> PlanAnswer:
        """No plan: a CAV before the entry stays in the zone unplanned (and blocks its path)
        until it exits; one inside yields, an occupant (see `occupy`)."""
        if not query.s0:
            self._unplanned[query.vehicle] = query
        return PlanAnswer(
            query.vehicle, query.path, False, query.t0, 0.0, 0.0, 0.0, 0.0, 0.0, binding, reason
        )

    def exit(self, vehicle: str) -> None:
        """Forget `vehicle` (it left the zone); unknown vehicles are ignored."""
        self._held.pop(vehicle, None)
        self._answered.pop(vehicle, None)
        self._unplanned.pop(vehicle, None)
        self._occupants.pop(vehicle, None)

    # --- uncontrolled cars --------------------------------------------------------------
    @property
    def occupants(self) -> tuple[Occupant, ...]:
        return tuple(self._occupants.values())

    def occupy(self, occ: Occupant) -> None:
        """Set the state of an uncontrolled car on one of the zone's paths (a CAV that held a
        plan gives it up: it is uncontrolled now)."""
        if occ.path not in self.zone.paths:
            raise ValueError(f"path {occ.path!r} is not in zone {self.zone.id!r}")
        self._held.pop(occ.vehicle, None)
        self._answered.pop(occ.vehicle, None)
        self._unplanned.pop(occ.vehicle, None)
        self._occupants[occ.vehicle] = occ

    def vacate(self, vehicle: str) -> None:
        """`vehicle` is no longer an occupant (it left, or is beyond the horizon)."""
        self._occupants.pop(vehicle, None)

    def violations(self) -> list[str]:
        """The held plans that no longer keep clear of every occupant, in planning order."""
        out = []
        for held in self._held.values():
            traj = held.trajectory
            variants = self._reservations(held.vehicle, held.path, traj.t0, traj.c, traj.d,
                                          front_at=lambda t, traj=traj: _at(traj, t))
            if not any(all(reservation_slack(traj, r.p_i, r.t_from, r.t_to, self.safety) >= 0.0
                           for r, _ in variant) for variant in variants):
                out.append(held.vehicle)
        return out

    def _reservations(self, vehicle: str, path: str, t0: float, v0: float, s0: float = 0.0,
                      margin: float = 0.0, front_at: Callable[[float], float] | None = None,
                      ) -> list[list[tuple[ReservationConstraint, str]]]:
        """The reservations a plan of `vehicle` on `path` from s0 at t0 with v0 must keep, one
        list per combination of the ways past the merges with occupants (see module doc);
        each latest departure `margin` [s] later. Points at or behind s0 are passed.
        `front_at(t)`: where its front is at t, to tell the occupants ahead of it in its lane
        (default: from s0 at t0 back at v0)."""
        fixed: list[tuple[ReservationConstraint, str]] = []
        choices: list[tuple[list[tuple[ReservationConstraint, str]], ...]] = []
        S = self.zone.paths[path].length  # noqa: N806 — the paper's symbol
        conflicts = self.zone.conflicts_of(path)
        for occ in self._occupants.values():
            if occ.vehicle == vehicle:
                continue
            env = self.envelope
            s_now = front_at(occ.t) if front_at else s0 - max(0.0, t0 - occ.t) * v0
            lane = self._lane_end(path, occ.path)
            if lane is not None and occ.s - self._offset(path, occ.path) > s_now:
                if lane > s0:  # ahead in i's lane: only ever after it
                    points = [(c.s_i, c.node) for c in conflicts if c.s_i <= lane]
                    fixed += self._after(occ, [*points, (lane, "exit")], path, occ.path, t0, env,
                                         margin, s0)
                continue
            for con in conflicts:
                if con.path_j != occ.path or con.kind == "diverge":
                    continue
                win = window(occ, con.s_j, env, self.safety)
                rest = [(c.s_i, c.node) for c in conflicts if c.s_i > con.s_i] + [(S, "exit")]
                shift = con.s_j - con.s_i
                if con.s_i <= s0:  # i has passed the point: at a merge the two share a lane
                    if con.kind == "merge" and occ.s - shift > s_now:  # and it is ahead
                        fixed += self._after(occ, rest, path, occ.path, t0, env, margin, s0,
                                             offset=shift)
                    continue
                if win is None:  # its rear is past the point: at a merge, ahead of i on the rest
                    if con.kind == "merge":
                        fixed += self._after(occ, rest, path, occ.path, t0, env, margin, s0,
                                             offset=shift)
                    continue
                win = (win[0], win[1] + margin)
                label = f"reserved:{occ.vehicle}@{con.node}"
                if con.kind == "cross":
                    fixed.append((ReservationConstraint(con.s_i, *win), label))
                    continue
                before = [(ReservationConstraint(con.s_i, win[0], t0 + _FAR), label)]
                after = self._after(occ, [(con.s_i, con.node), *rest], path, occ.path, t0, env,
                                    margin, s0, offset=shift)
                choices.append((before, after))
        return [fixed + [r for part in combo for r in part]
                for combo in itertools.product(*choices)] if choices else [fixed]

    def _after(self, occ: Occupant, points: list[tuple[float, str]], path: str, occ_path: str,
               t0: float, env: Envelope, margin: float, s0: float = 0.0,
               offset: float | None = None) -> list[tuple[ReservationConstraint, str]]:
        """Pass-after-only reservations at i's zone-local `points` ahead of s0 (the occupant's
        s = s + offset)."""
        out = []
        shift = offset if offset is not None else self._offset(path, occ_path)
        for s_i, node in points:
            win = window(occ, s_i + shift, env, self.safety)
            if win is not None and s_i > s0:
                out.append((ReservationConstraint(s_i, t0 - _FAR, win[1] + margin),
                            f"reserved:{occ.vehicle}@{node}"))
        return out

    def _lane_end(self, path: str, other: str) -> float | None:
        """Where i's lane stops being `other`'s (zone-local on `path`), or None if they are
        not one lane from the entry: the exit for one path, the split for a diverge."""
        if other == path:
            return self.zone.paths[path].length
        for c in self.zone.conflicts_of(path):
            if c.kind == "diverge" and c.path_j == other and not _joined_before(self.zone, path, c):
                return c.s_i
        return None

    def _offset(self, path: str, other: str) -> float:
        """s on `other` minus s on `path` along their shared lane."""
        for c in self.zone.conflicts_of(path):
            if c.path_j == other and c.kind == "diverge":
                return c.s_j - c.s_i
        return 0.0

    # --- requests -----------------------------------------------------------------------
    def requests(self, query: PlanQuery) -> list[tuple[PlanRequest, dict[str, str]]]:
        """The planning requests for `query` (one per way past merges with occupants), each
        with its constraint labels as vehicle@node names."""
        request, names = self.request(query)
        out = []
        seen = query.seen
        front_at = (lambda t: seen[1]) if seen is not None else None  # mocap: 10 ms apart
        for variant in self._reservations(query.vehicle, query.path, query.t0, query.v0,
                                          query.s0, self.margin_s, front_at):
            labels = dict(names)
            labels.update({f"reserved:{k}": label for k, (_, label) in enumerate(variant)})
            out.append((replace(request, reserved=tuple(r for r, _ in variant)), labels))
        return out

    def request(self, query: PlanQuery) -> tuple[PlanRequest, dict[str, str]]:
        """The planning request for `query` among the held plans (occupants aside), and its
        constraint labels as vehicle@node names."""
        return self._request(query)[0]

    def _request(self, query: PlanQuery
                 ) -> tuple[tuple[PlanRequest, dict[str, str]], list[_Follower]]:
        """`request`, and the held plans that will be behind the CAV in its lane (from inside
        the zone only: an entering CAV has none, FCFS), which its plan must not close on.

        Lane order is by position at t0: the car ahead is the nearest held plan in front."""
        if query.path not in self.zone.paths:
            raise ValueError(f"path {query.path!r} is not in zone {self.zone.id!r}")
        if query.vehicle in self._held:
            raise ValueError(f"{query.vehicle!r} already holds a plan in zone {self.zone.id!r}")
        t0, s0 = query.t0, query.s0
        length_s = self.zone.paths[query.path].length
        if not 0.0 <= s0 < length_s:
            raise ValueError(f"s0 = {s0} m is not inside zone {self.zone.id!r} ({length_s} m)")
        followers: list[_Follower] = []
        ahead_s, ahead = self._nearest_ahead(query, self._on(query.path), 0.0, followers)
        rear: list[RearConstraint] = []
        lateral: list[LateralConstraint] = []
        merge: list[MergeConstraint] = []
        names: dict[str, str] = {}
        if ahead is not None:
            names[f"rear:{len(rear)}"] = f"rear:{ahead.vehicle}"
            rear.append(RearConstraint(ahead.trajectory, ahead.length))
        for con in self.zone.conflicts_of(query.path):
            others = self._on(con.path_j)
            shift = con.s_j - con.s_i  # s on path_j minus s on i's path at the point
            if con.kind == "cross":
                for other in others:
                    if con.s_i <= s0 or other.trajectory.d >= con.s_j:
                        continue  # one of the two passed the point before this plan began
                    names[f"lateral:{len(lateral)}"] = f"lateral:{other.vehicle}@{con.node}"
                    j = other.trajectory
                    lateral.append(LateralConstraint(  # each car is past when its rear is
                        j, con.s_i, con.s_j, min(con.s_i + query.length, length_s),
                        min(con.s_j + other.length, _at(j, j.tf))))
            elif con.kind == "merge":
                for other in others:
                    d = other.trajectory.d
                    if con.s_i <= s0 or d >= con.s_j:  # one is on the shared rest: lane order
                        if _at(other.trajectory, t0) - shift >= s0:
                            names[f"rear:{len(rear)}"] = f"rear:{other.vehicle}@{con.node}"
                            rear.append(RearConstraint(other.trajectory, other.length, shift))
                        else:
                            followers.append(_Follower(other, -shift))
                        continue
                    near_j = None if con.near_j is None else max(con.near_j, d)
                    names[f"merge:{len(merge)}"] = f"merge:{other.vehicle}@{con.node}"
                    merge.append(MergeConstraint(other.trajectory, other.length, con.s_i,
                                                 con.s_j, con.near_i, near_j))
            elif (others and con.s_i > s0 and not _joined_before(self.zone, query.path, con)):
                # diverge of lanes shared from the zone entry (after a merge inside the zone,
                # the merge constraint already orders the two and keeps them apart)
                # side by side they still touch after the point: the lane is shared until the
                # car ahead is clear of the other path (a lane change starting there)
                on_lane = [o for o in others if o.trajectory.d < con.s_j]
                back: list[_Follower] = []
                last_s, last = self._nearest_ahead(query, on_lane, shift, back)
                mine = con.s_i if con.clear_i is None else con.clear_i
                theirs = con.s_j if con.clear_j is None else con.clear_j
                followers += [_Follower(f.plan, f.offset, mine) for f in back]
                if last is not None and last_s < ahead_s:  # farther ones are ahead of `ahead`
                    names[f"rear:{len(rear)}"] = f"rear:{last.vehicle}@{con.node}"
                    rear.append(RearConstraint(last.trajectory, last.length, shift, theirs))
        request = PlanRequest(
            S=length_s,
            v0=query.v0,
            t0=t0,
            limits=self.limits if query.vmax is None or query.vmax >= self.limits.vmax
            else replace(self.limits, vmax=max(query.vmax, self.limits.vmin)),
            safety=self.safety,
            rear=tuple(rear),
            lateral=tuple(lateral),
            merge=tuple(merge),
            length=query.length,
            s0=s0,
            stretches=self._stretches[query.path],
        )
        return (request, names), followers

    def _nearest_ahead(self, query: PlanQuery, plans: list[StoredPlan], shift: float,
                       behind: list[_Follower]) -> tuple[float, StoredPlan | None]:
        """(its s at t0 on the query's path, the plan) nearest in front of the query's start
        among `plans` on a lane it shares (their s = its s + shift); (inf, None) if none. The
        plans behind go to `behind` — out of FCFS order for an entering CAV."""
        best_s, best = math.inf, None
        for other in plans:
            at = _at(other.trajectory, query.t0) - shift
            if at >= query.s0:
                if at < best_s:
                    best_s, best = at, other
            elif query.s0:
                behind.append(_Follower(other, -shift))
            else:
                raise ValueError(
                    f"{query.vehicle!r} entered at {query.t0} s, after {other.vehicle!r} "
                    f"which is already planned on its lane ({other.path!r}): out of FCFS order")
        return best_s, best

    def _closes_on(self, query: PlanQuery, traj: Trajectory) -> str:
        """The first held plan behind the new plan in its lane that the plan would close on
        ('' if none): rear-end safety of each with the new plan as its leader. An entering
        CAV has none (one would be out of FCFS order)."""
        if not query.s0:
            return ""
        _, followers = self._request(query)
        for f in followers:
            end = traj.time_at(f.until) if f.until is not None else math.inf
            if rear_slack(f.plan.trajectory, traj, query.length, self.safety, f.offset,
                          end=end) < 0.0:
                return f.plan.vehicle
        return ""

    def _on(self, path: str) -> list[StoredPlan]:
        return [p for p in self._held.values() if p.path == path]


_FAR = 1e6  # [s] a window edge no plan reaches: that way past the point is ruled out


@dataclass(frozen=True, slots=True)
class _Follower:
    """A held plan behind a new one in its lane: `offset` maps the new plan's s onto its path;
    they share the lane until the new plan's front reaches `until` (None: to the exit)."""

    plan: StoredPlan
    offset: float
    until: float | None = None


def _at(traj: Trajectory, t: float) -> float:
    """[m] a held plan's front at t: before its start and after its end at its speed there."""
    if t <= traj.t0:
        return traj.d - traj.c * (traj.t0 - t)
    if t >= traj.tf:
        return traj.position(traj.tf) + traj.velocity(traj.tf) * (t - traj.tf)
    return traj.position(t)


def _joined_before(zone: Zone, path: str, diverge: Conflict) -> bool:
    """Whether `path` merged with the diverging path earlier in the zone."""
    return any(c.kind == "merge" and c.path_j == diverge.path_j and c.s_i < diverge.s_i
               for c in zone.conflicts_of(path))


def _rename(binding: str, names: dict[str, str]) -> str:
    """ "lateral:3:A" → "lateral:car7@n2:A" using the request's labels."""
    kind, _, rest = binding.partition(":")
    index, _, part = rest.partition(":")
    name = names.get(f"{kind}:{index}")
    if name is None:
        return binding
    return f"{name}:{part}" if part else name
