"""One CAV as the mainframe drives it: where it is, which mode it is in, what it is told.

Pure core of the mainframe's per-CAV thread: poses in (`on_pose`), references out (`step`).

Positions: the car is tracked by its rear axle (what the agent follows and mocap reports); the
planner reasons about its front bumper (`front_offset` ahead), as the safety constraints do.
Modes:
  staged   at rest before its start; nothing to send (the agent holds it)
  release  constant acceleration from rest to its entry speed, then cruise, so that it enters
           its first zone at `release_s` (one cubic, extrapolated at its final speed); behind
           a car that has stopped it turns to cruise
  cruise   IDM behind its leader outside zones; a platoon member (`follow`) close behind it
           hands the following to its agent's cooperative law (a `follow` reference)
  zone     following its coordinator's plan (optimal controller)
  baseline the zone's yield/stop controller (baseline controller)
  fallback no feasible plan: stop before the zone entry (short of the car ahead), then retry
           from rest
  yield    its plan was broken inside the zone — by an uncontrolled car (a human driver, a
           failed car), by a stopped car ahead, or by falling `PLAN_DEVIATION_M` off it — and
           no plan for the rest of the pass was found: IDM, holding short of each conflict
           point an uncontrolled car with priority may reach first, and itself an uncontrolled
           occupant of the zone; it asks again every `replan_s` until it has a plan or exits
  parked   done with its passes: IDM to a stop at its park point
  human    not ours: a human drives it; the mainframe only tracks it
  failed   its agent is gone (liveliness): tracked as an obstacle until the agent is back,
           then handed back from where it stands (`rejoin`)
At `plan_ahead_m` before a zone entry (front bumper) it asks for a plan with the entry time it
will keep by holding its speed; if there is none it has room to stop before the entry. A plan
that an update of an uncontrolled car breaks (`broken`) is asked for again: before the entry
from the entry, inside the zone for the rest of the pass (`_replan`, ALGORITHM.md §8).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Literal

from mainframe.coordinator import PlanAnswer, PlanQuery
from mainframe.idm import IdmParams, acceleration
from mainframe.roadmap import Path, RoadMap

NS = 1_000_000_000
STEP_PERIOD_NS = 20_000_000  # a CAV steps at most this often (50 Hz, as the agents control)
STEP_GAP_NS = STEP_PERIOD_NS * 3 // 4  # the least time between two steps: one per period
Mode = Literal["staged", "release", "cruise", "zone", "baseline", "fallback", "yield", "parked",
               "human", "failed"]
PLAN_DEVIATION_M = 0.15  # [m] a car this far behind or ahead of its zone plan has lost it
STOP_GAP_M = 0.1  # [m] a stop point keeps this far behind the car ahead
GUARD_DECEL = 0.4  # [m/s²] the agent's controlled stop: what a car can count on to stop
BOX_ROOM_M = 0.12  # [m] past a zone's exit, beyond a car's length, for the next to leave it
LEADER_STOPPED = 0.05  # [m/s] a car ahead this slow counts as stopped
REJOIN_FALLBACK_M = 1.0  # [m] a car handed back this close before a zone starts from rest
REPLAN_ACCEL = 0.3  # [m/s²] the run-up to a plan from inside the zone, to its start speed …
REPLAN_LEAD_S = 0.2  # [s] … at least this long: the plan reaches the agent before it starts
REPLAN_REST_M = 0.3  # [m] closer than this to the exit a car yields out rather than re-plans
FOLLOW_RANGE_M = 0.9  # [m] a platoon member this near its car ahead lets its agent follow …
FOLLOW_END_M = 2.0  # [m] … until this far before a zone: IDM opens the gap a plan needs


@dataclass(frozen=True, slots=True)
class Ref:
    """A reference for the agent, in the message's terms (times in Unix ns)."""

    kind: Literal["trajectory", "speed", "follow", "stop"]
    path: str
    valid_until_ns: int = 0  # set when sent (`CavCore.step`)
    s0: float = 0.0  # trajectory: rear-axle s at τ = 0
    t0_ns: int = 0
    tf_ns: int = 0
    a: float = 0.0
    b: float = 0.0
    c: float = 0.0
    d: float = 0.0
    speed: float = 0.0  # speed: set-point and feed-forward acceleration
    accel: float = 0.0
    stop_s: float | None = None  # stop: rear-axle s to stop at
    leader: str = ""  # follow: the car ahead (and `speed`: the most it drives) …
    headway_s: float = 0.0  # … its time gap [s] …
    standstill_m: float = 0.0  # … and its body gap at rest [m]

    def position(self, t_ns: int) -> float:
        """A trajectory's rear-axle s at t (unwrapped): its start before t0, its final speed
        after tf — as the agent tracks it."""
        tau = (min(max(t_ns, self.t0_ns), self.tf_ns) - self.t0_ns) / NS
        p = ((self.a * tau + self.b) * tau + self.c) * tau + self.d
        if t_ns > self.tf_ns:
            p += ((3 * self.a * tau + 2 * self.b) * tau + self.c) * (t_ns - self.tf_ns) / NS
        return self.s0 + p


@dataclass(frozen=True, slots=True)
class ZoneOnPath:
    zone: str
    entry: float  # [m] path s of the zone entry
    length: float  # [m] S


@dataclass(frozen=True, slots=True)
class Event:
    """Something the results are made of: a plan, a zone entry or exit, a pass completed."""

    kind: Literal["plan", "entry", "exit", "no_plan", "done", "failed", "rejoined"]
    vehicle: str
    zone: str
    t_ns: int
    v: float = 0.0
    answer: PlanAnswer | None = None
    compute_us: float = 0.0


@dataclass(slots=True)
class Others:
    """What a CAV needs from the rest of the world at one step."""

    leader: Callable[[CavCore], tuple[float, float]]  # → (net gap [m], leader speed [m/s])
    plan: Callable[[str, PlanQuery], tuple[PlanAnswer, float]]  # → (answer, compute µs)
    exit: Callable[[str, str], None]  # (zone, vehicle)
    baseline: Callable[[str, str], float | None]  # (zone, vehicle) → accel, None: not held
    occupy: Callable[[str, CavCore], None] = lambda zone, cav: None  # it is uncontrolled now
    hold: Callable[[str, CavCore], float | None] = lambda zone, cav: None  # → path s to stop at


class SpeedEstimator:
    """Speed from recent positions by least squares: mocap noise (0.5 mm at 100 Hz) would
    make a two-point difference jitter by ~0.07 m/s; ten points bring it to a few mm/s."""

    def __init__(self, window: int = 10) -> None:
        self._pts: deque[tuple[float, float]] = deque(maxlen=window)

    def add(self, t_s: float, s: float) -> None:
        self._pts.append((t_s, s))

    def reset(self) -> None:
        self._pts.clear()

    def speed(self) -> float:
        pts = self._pts
        n = len(pts)
        if n < 3:
            return 0.0
        t0, s0 = pts[-1]  # both from the latest: Unix seconds squared would lose the digits,
        st = ss = stt = sts = 0.0  # and a car standing still reads exactly 0
        for t, s in pts:  # one pass: the mainframe asks 50 times a second for every car
            t -= t0
            s -= s0
            st += t
            ss += s
            stt += t * t
            sts += t * s
        var = stt - st * st / n
        if var <= 1e-18:
            return 0.0
        return (sts - st * ss / n) / var


@dataclass(slots=True)
class CavParams:
    front_offset: float = 0.0875  # [m] rear axle → front bumper (wheelbase + front overhang)
    length: float = 0.1  # [m]
    plan_ahead_m: float = 0.35  # [m] room to stop from 0.5 m/s at 0.45 m/s² before the entry
    passes: int = 1
    controller: Literal["optimal", "baseline"] = "optimal"
    vmin: float = 0.15
    vmax: float = 0.5
    baseline_range: float = 2.0  # [m] the baseline controls from this far before the entry
    ref_valid_s: float = 1.0  # [s] a reference is stale after this (mainframe or link gone)
    renew_s: float = 0.1  # [s] a standing reference is sent again this often (9 may be lost)
    speed_period_s: float = 0.05  # [s] speed set-points at 20 Hz
    step_s: float = 0.019  # [s] the mode machine at 50 Hz: every other pose at 100 Hz
    retry_s: float = 0.5  # [s] between plan attempts in fallback
    lap_on: bool = False  # a loop's car, its passes done, laps on (still coordinated)
    replan_s: float = 0.25  # [s] between plan attempts from inside the zone while yielding
    improve_s: float = 1.0  # [s] between asks for a faster plan while one waits for a human
    follow: str | None = None  # a platoon member: outside zones its agent follows this car
    headway_s: float = 0.6  # [s] … at this time gap (CACC, vehicle_agent/cacc.py)
    standstill_m: float = 0.1  # [m] … and this body gap at rest
    dip: tuple[int, int, float, float] | None = None  # (from, to [ns], speed [m/s], decel
    # [m/s²]): a speed disturbance, eased into


@dataclass(slots=True)
class CavCore:
    id: str
    path_id: str
    road: RoadMap
    idm: IdmParams
    params: CavParams
    epoch_ns: int  # the run's t = 0: the coordinators count time in seconds from here
    start_ns: int  # when it starts moving
    release_ns: int  # when its front reaches its first zone entry
    entry_speed: float
    stage_s: float  # [m] rear-axle s where it waits
    mode: Mode = "staged"
    s: float = 0.0  # [m] rear-axle s on its path (wrapped on a closed path)
    odometer: float = 0.0  # [m] distance driven along the path (unwrapped)
    v: float = 0.0  # [m/s]
    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0
    pose_ns: int = 0
    zone: ZoneOnPath | None = None  # the zone it is in or approaching
    passes_done: int = 0
    events: list[Event] = field(default_factory=list)
    _speed: SpeedEstimator = field(default_factory=SpeedEstimator)
    _v_cmd: float = 0.0
    _last_ns: int = 0
    _next_retry_ns: int = 0
    _entered: bool = False
    _queued: Ref | None = None  # a plan to send when its run-up ends (after a fallback)
    _current: Ref | None = None  # the reference that stands
    plan: Ref | None = None  # the coordinator's plan while in a zone (None: no plan)
    broken: bool = False  # set from another thread: an uncontrolled car broke the plan
    manual: bool = False  # set from another thread: its agent reports manual mode
    agent_gone: bool = False  # set from another thread: its agent's liveliness token went
    agent_back: bool = False  # set from another thread: the token is back (agent restarted)
    failed_ns: int = 0  # when its agent was found gone
    gone_ns: int = 0  # set from another thread: when its agent's token went
    yield_since_ns: int = 0  # when it began to yield: earlier yielders have priority
    _next_replan_ns: int = 0
    _next_improve_ns: int = 0
    _answer: PlanAnswer | None = None  # the plan in force, as the coordinator gave it
    _sent_ns: int = 0
    _limited: dict[float, IdmParams] = field(default_factory=dict)  # IDM under each limit

    @property
    def path(self) -> Path:
        return self.road.paths[self.path_id]

    @property
    def front(self) -> float:
        """[m] path s of the front bumper (unwrapped: may exceed a closed path's length)."""
        return self.s + self.params.front_offset

    def _idm_here(self) -> IdmParams:
        """IDM with its desired speed lowered to the limit where the front is (a limit sign
        is obeyed when passed: what a driver does, and the baseline of a speed-reduction
        zone; a plan has the car at the limit before it), or by a scenario's disturbance."""
        lim = self.path.speed_limit_at(self.front)
        dip = self._dip()
        if dip is not None:
            lim = min(lim, dip[2])
        if lim >= self.idm.v0:
            return self.idm
        p = self._limited.get(lim)
        if p is None:
            p = self._limited[lim] = replace(self.idm, v0=lim)
        return p

    def _dip(self) -> tuple[int, int, float, float] | None:
        """The scenario's disturbance, while it lasts (at this step's time)."""
        dip = self.params.dip
        return dip if dip is not None and dip[0] <= self._last_ns < dip[1] else None

    def zones(self) -> list[ZoneOnPath]:
        """The zones on this path, by entry s."""
        out = [ZoneOnPath(z.id, zp.entry_s, zp.length)
               for z in self.road.zones.values() if (zp := z.paths.get(self.path_id))]
        return sorted(out, key=lambda z: z.entry)

    def _next_zone(self) -> ZoneOnPath | None:
        """The first zone whose entry lies ahead of the car (on a loop it may start
        anywhere outside its zones), or None if it has none."""
        zones = self.zones()
        if not self.path.closed or not zones:
            return zones[0] if zones else None
        front = self.s + self.params.front_offset
        return min(zones, key=lambda z: (z.entry - front) % self.path.length)

    def ahead(self, target: float) -> float:
        """[m] how far `target` (path s) is ahead of the front bumper, along the path."""
        d = target - (self.s + self.params.front_offset)
        if self.path.closed:
            d %= self.path.length
            if d > self.path.length - 1.0:  # just passed it: slightly behind, not a lap ahead
                d -= self.path.length
        return d

    # --- inputs -----------------------------------------------------------------------
    def on_pose(self, x: float, y: float, yaw: float, t_ns: int) -> None:
        hint = self.s if self.pose_ns else None
        proj = self.path.project(x, y, yaw, hint=hint)
        if self.pose_ns:
            self.odometer += self.path.delta(self.s, proj.s)
        self.s, self.x, self.y, self.yaw = proj.s, x, y, yaw
        self.pose_ns = t_ns
        self._speed.add(t_ns / NS, self.odometer)
        self.v = self._speed.speed()

    def rejoin(self, now_ns: int) -> None:
        """Back under control after its agent failed, from where it stands: inside its zone it
        yields, just before it starts from rest on a new plan, elsewhere it cruises."""
        self.plan = self._queued = self._current = None
        self._v_cmd = 0.0
        self.agent_gone = self.agent_back = False
        self.events.append(Event("rejoined", self.id, self.zone.zone if self.zone else "",
                                 now_ns, self.v))
        z = self.zone
        if z is None:
            self.mode = "parked"
            return
        into = self.path.delta(z.entry, self.front)  # [m] past the entry (< 0: before it)
        self._entered = 0.0 <= into
        if self._entered:  # inside (or rolled past the exit: the yield step sees it out)
            # it keeps the place in the yield order it had when it failed: those that began
            # to yield for it must not wait for it in turn
            self.mode, self.yield_since_ns = "yield", self.failed_ns or now_ns
        elif into >= -REJOIN_FALLBACK_M:
            self.mode, self._next_retry_ns = "fallback", now_ns
        else:
            self.mode = "cruise"

    # --- the step ---------------------------------------------------------------------
    def step(self, now_ns: int, others: Others) -> Ref | None:
        """The reference to send now, or None: nothing new and not yet time to renew it.

        Every reference is valid for `ref_valid_s` only and renewed every `renew_s` while it
        stands (speed set-points: sent at most every `speed_period_s`), so that a car whose
        mainframe (or link) is gone stops on its own within about half a second. The mode
        machine runs at most every `step_s` (callers may call on every pose).
        """
        p = self.params
        if self._last_ns and now_ns - self._last_ns < p.step_s * NS:
            return None
        ref = self._decide(now_ns, others)
        if ref is not None:
            same_kind = self._current is not None and self._current.kind == ref.kind
            self._current = ref
            if not (ref.kind == "speed" and same_kind and
                    now_ns - self._sent_ns < p.speed_period_s * NS):
                return self._emit(now_ns)
            return None
        if self._current is None:
            return None
        period = p.speed_period_s if self._current.kind == "speed" else p.renew_s
        return self._emit(now_ns) if now_ns - self._sent_ns >= period * NS else None

    def _emit(self, now_ns: int) -> Ref:
        assert self._current is not None
        self._sent_ns = now_ns
        return replace(self._current, valid_until_ns=now_ns + int(self.params.ref_valid_s * NS))

    def _decide(self, now_ns: int, others: Others) -> Ref | None:
        """What the mode machine wants the car to do now, if anything new."""
        dt = min(0.2, (now_ns - self._last_ns) / NS) if self._last_ns else 0.0
        self._last_ns = now_ns
        if self.mode == "staged":
            if now_ns < self.start_ns:
                return None
            self.mode = "release"
            self.zone = self._next_zone()
            return self._release_ref(self.stage_s, self.start_ns, self.release_ns)
        if self.mode == "release":
            return self._approach(now_ns, others)
        if self.mode == "zone" and self.broken:
            self.broken = False
            return self._broken(now_ns, others, dt)
        if self.mode == "yield":
            return self._yield(now_ns, others, dt)
        if self.mode == "zone":
            if self._queued is not None and now_ns >= self._queued.t0_ns:
                ref, self._queued = self._queued, None
                return self._in_zone(now_ns, others) or ref
            return self._in_zone(now_ns, others)
        if self.mode == "fallback":
            return self._fallback(now_ns, others)
        if self.mode == "baseline":
            return self._baseline(now_ns, others, dt)
        return self._cruise(now_ns, others, dt)


    # --- modes --------------------------------------------------------------------------
    def _release_ref(self, s_from: float, t_start: int, t_entry: int) -> Ref:
        """From rest at `s_from`: constant acceleration to the entry speed, then cruise, so that
        the front bumper reaches the zone entry at `t_entry`.

        Over the run-up d in T = t_entry − t_start, accelerating for t_a then cruising at v:
        v t_a / 2 + v (T − t_a) = d, so t_a = 2 (T − d / v), which needs d/v < T ≤ 2 d/v.
        """
        assert self.zone is not None
        v = self.entry_speed
        run_up = self.zone.entry - (s_from + self.params.front_offset)
        if self.path.closed:
            run_up %= self.path.length
        total = (t_entry - t_start) / NS
        t_acc = min(max(2.0 * (total - run_up / v), 1e-3), total)
        return Ref("trajectory", self.path_id, s0=s_from, t0_ns=t_start,
                   tf_ns=t_start + int(t_acc * NS), b=v / (2.0 * t_acc))

    def _approach(self, now_ns: int, others: Others) -> Ref | None:
        """Before a zone: ask for the plan at the planning point; meanwhile hold course."""
        z = self.zone
        if z is None:
            return None
        d = self.ahead(z.entry)
        if self.params.controller == "baseline":
            if d <= self.params.baseline_range:
                self.mode = "baseline"
            elif self.mode == "release":
                # no coordinator orders the run-ups: one that would close on the car ahead
                # (IDM would brake for it) gives way to IDM (seen: beltway cars released
                # behind later ones drove their run-ups into them, on the brake each time)
                gap, v_lead = others.leader(self)
                a = acceleration(self.v, gap, v_lead, self._idm_here())
                if gap != math.inf and a < 0.0:
                    self.mode = "cruise"
                    self._v_cmd = self.v
                    return self._speed_ref(a, 0.0)
            return None
        if self._leader_too_close(others):
            # off the run-up's schedule, no plan asked for: a plan's run-up would drive at
            # the car ahead — follow it, and plan from where it is once it has moved on
            if self.mode == "release":
                self.mode = "cruise"
                self._v_cmd = self.v
                return self._speed_ref(acceleration(self._v_cmd, *others.leader(self),
                                                    self._idm_here()), 0.0)
            return None
        if d > self.params.plan_ahead_m:
            return None
        if self.mode == "release" and self.release_ns > now_ns:
            t0, v0 = self.release_ns, self.entry_speed  # the run-up's own entry, exactly
            return self._ask(z, t0, v0, now_ns, others, hold=True)
        v = max(self.v, 0.0)
        v0 = min(max(v, self.params.vmin), self.params.vmax)
        lag = max(now_ns - self.pose_ns, 0) / NS  # the pose is this old
        d = max(d - v * lag, 0.0)
        t0 = now_ns + int(2.0 * d / max(v + v0, 0.05) * NS)  # v to v0 evenly over d
        ref = self._ask(z, t0, v0, now_ns, others, hold=True)
        if ref is None and self._queued is not None:
            return self._run_up(now_ns, t0, v, v0, lag)
        return ref

    def _run_up(self, now_ns: int, t0: int, v: float, v0: float, lag: float) -> Ref:
        """To the zone entry at t0 at the plan's v0, from the speed the car has. The reference
        in force would not do it: a car queued behind another is slower than vmin, and IDM's
        set-point (just out of a zone, above its desired speed) brakes — held, the car would
        enter late or slow and chase its plan, an overshoot past vmax (seen: 0.58 m/s)."""
        span = max((t0 - now_ns) / NS, 1e-3)
        return Ref("trajectory", self.path_id, s0=self.s + v * lag, t0_ns=now_ns, tf_ns=t0,
                   b=(v0 - v) / (2.0 * span), c=v)

    def _query(self, t0_ns: int, v0: float, s0: float = 0.0) -> PlanQuery:
        """A query, with where the car is now (its last pose): lane order against the human
        cars around it."""
        seen = None
        if self.zone is not None and self.pose_ns:
            seen = ((self.pose_ns - self.epoch_ns) / NS, self.path.delta(self.zone.entry,
                                                                         self.front))
        return PlanQuery(self.id, self.path_id, (t0_ns - self.epoch_ns) / NS, v0,
                         self.params.length, s0, seen, self.params.vmax)

    def _adopt(self, z: ZoneOnPath, answer: PlanAnswer) -> Ref:
        """The coordinator's plan as the car's, kept as the answer too (`_improve`)."""
        self._answer = answer
        self._next_improve_ns = 0
        return self._plan_ref(z, answer)

    def _plan_ref(self, z: ZoneOnPath, answer: PlanAnswer) -> Ref:
        """The plan as a rear-axle reference: the planner's p is the front bumper's."""
        s0 = self.path.wrap(z.entry - self.params.front_offset)
        tf = self.epoch_ns + round(answer.tf * NS)
        return Ref("trajectory", self.path_id, s0=s0,
                   t0_ns=self.epoch_ns + round(answer.t0 * NS), tf_ns=tf,
                   a=answer.a, b=answer.b, c=answer.c, d=answer.d)

    def _ask(self, z: ZoneOnPath, t0: int, v0: float, now_ns: int, others: Others,
             hold: bool = False) -> Ref | None:
        """A plan entering at t0 with v0. `hold`: the reference in force brings the car to the
        entry at t0 (the run-up's own entry, or its speed held): it stays until t0 and the plan
        takes over there. Sent at once, the plan would have the car at the entry already (a
        trajectory holds its start before t0): the car would lunge for it, arrive early and
        brake — a dip at every entry."""
        if self._box_blocked(z, others):  # no plan asked: it could not leave the zone
            self.events.append(Event("no_plan", self.id, z.zone, now_ns, v0, None))
            self.mode = "fallback"
            self._next_retry_ns = now_ns + int(self.params.retry_s * NS)
            return self._stop_before_entry(others)
        answer, us = others.plan(z.zone, self._query(t0, v0))
        if answer.feasible:
            self.events.append(Event("plan", self.id, z.zone, now_ns, v0, answer, us))
            self.mode = "zone"
            self._entered = False
            self.plan = self._adopt(z, answer)
            if hold and self.plan.t0_ns > now_ns:
                self._queued = self.plan
                return None
            return self.plan
        self.events.append(Event("no_plan", self.id, z.zone, now_ns, v0, answer, us))
        self.mode = "fallback"
        self._next_retry_ns = now_ns + int(self.params.retry_s * NS)
        return self._stop_before_entry(others)

    def _stop_before_entry(self, others: Others) -> Ref:
        """Stop 5 cm before the zone entry — or short of the car ahead, if that is nearer:
        the car ahead may itself be waiting there."""
        z = self.zone
        assert z is not None
        to_entry = self.ahead(z.entry) - 0.05
        gap, _ = others.leader(self)
        stop_in = max(0.0, min(to_entry, gap - STOP_GAP_M))
        return Ref("stop", self.path_id, stop_s=self.path.wrap(self.s + stop_in))

    def _box_blocked(self, z: ZoneOnPath, others: Others) -> bool:
        """Don't block the box: the car ahead in the lane stands inside the zone or within a
        car's room past its exit. A plan sees only the zone, so a car planned in would meet
        that car and stop inside (seen in the city: a queue at one junction's entry reaching
        back into the next junction upstream)."""
        gap, v_lead = others.leader(self)
        if gap == math.inf or v_lead > LEADER_STOPPED:
            return False
        room = self.params.length + BOX_ROOM_M
        return gap < self.ahead(z.entry + z.length) + room

    def _leader_too_close(self, others: Others) -> bool:
        """Whether the car ahead in the lane has (nearly) stopped nearer than this car needs
        to stop behind it at the agent's controlled-stop deceleration: a time trajectory does
        not see it, so the car must follow it instead (a leader stopped by a lost link, a
        fallback, a failure). A leader still moving is on its own plan, which keeps clear."""
        gap, v_lead = others.leader(self)
        if gap == math.inf or v_lead > LEADER_STOPPED:
            return False
        return gap < self.v * self.v / (2.0 * GUARD_DECEL) + STOP_GAP_M

    def _in_zone(self, now_ns: int, others: Others) -> Ref | None:
        z = self.zone
        assert z is not None
        if self._off_plan() or self._leader_too_close(others):  # a stopped car, a lost
            return self._broken(now_ns, others, 0.0)  # link, a hung process: it yields now
        d = self.ahead(z.entry)
        if not self._entered and d <= 0.0:
            self._entered = True
            self.events.append(Event("entry", self.id, z.zone, now_ns, self.v))
        if self._entered and self.ahead(z.entry + z.length) <= 0.0:
            return self._exit(now_ns, others)
        if self._entered and self._queued is None:
            self._improve(now_ns, others)
        return None

    def _improve(self, now_ns: int, others: Others) -> None:
        """A plan that waits out a human car's possible occupancy (its binding a reservation)
        is asked for again every `improve_s` from where the plan has the car `REPLAN_LEAD_S`
        on: the human may have gone by sooner than it might have. The car keeps its plan to
        there, then takes the new one (the minimal T from that state, of which the old plan's
        rest is a candidate); the coordinator keeps the old plan if another was planned
        against it or there is none. Not over a conflict point in those `REPLAN_LEAD_S`."""
        ans, z, p = self._answer, self.zone, self.params
        if ans is None or z is None or not ans.binding.startswith("reserved:") \
                or now_ns < self._next_improve_ns:
            return
        self._next_improve_ns = now_ns + int(p.improve_s * NS)
        t0_ns = now_ns + int(REPLAN_LEAD_S * NS)
        t0 = (t0_ns - self.epoch_ns) / NS
        if t0 >= ans.tf - p.improve_s:
            return
        tau = t0 - ans.t0
        if tau <= 0.0:  # the plan has not begun (the car is short of the entry): keep it
            return
        s0 = ((ans.a * tau + ans.b) * tau + ans.c) * tau + ans.d
        v0 = (3.0 * ans.a * tau + 2.0 * ans.b) * tau + ans.c
        into = self.path.delta(z.entry, self.front)
        if not p.vmin <= v0 <= p.vmax or any(
                x is not None and into < x <= s0 + self.idm.s0
                for c in self.road.zones[z.zone].conflicts_of(self.path_id)
                for x in (c.s_i, c.near_i)):
            return
        answer, us = others.plan(z.zone, self._query(t0_ns, v0, s0))
        if answer.feasible:  # the coordinator holds it in place of the old one
            self.events.append(Event("plan", self.id, z.zone, now_ns, v0, answer, us))
            self._queued = self.plan = self._adopt(z, answer)

    def _exit(self, now_ns: int, others: Others) -> Ref | None:
        z = self.zone
        assert z is not None
        if self.mode in ("zone", "yield"):
            others.exit(z.zone, self.id)
        self.plan = None
        self.events.append(Event("exit", self.id, z.zone, now_ns, self.v))
        self.passes_done += 1
        zones = self.zones()
        i = zones.index(z)
        target = self.params.passes * len(zones)
        lap_on = self.params.lap_on and self.path.closed
        if i + 1 < len(zones):
            self.zone = zones[i + 1]
        elif self.path.closed and (lap_on or self.passes_done < target):
            self.zone = zones[0]
        else:
            self.zone = None
        if self.passes_done == target or (self.passes_done > target and not lap_on):
            self.events.append(Event("done", self.id, z.zone, now_ns, self.v))
        if self.passes_done >= target and not lap_on:
            self.mode = "parked"
        else:
            self.mode = "cruise"
        self._v_cmd = self.v
        return None

    def _off_plan(self) -> bool:
        """Whether the car, at its last pose, is more than `PLAN_DEVIATION_M` from where its
        active plan has it (the pose's own time: link delay is not a deviation)."""
        plan = self.plan
        if plan is None or plan.kind != "trajectory" or self.pose_ns < plan.t0_ns:
            return False
        return abs(self.path.delta(self.path.wrap(plan.position(self.pose_ns)), self.s)) \
            > PLAN_DEVIATION_M

    def _broken(self, now_ns: int, others: Others, dt: float) -> Ref | None:
        """The plan no longer keeps clear of an uncontrolled car: before the entry ask again
        (no plan: stop before the entry), inside the zone yield."""
        z = self.zone
        assert z is not None
        others.exit(z.zone, self.id)
        self.plan = self._queued = None
        d = self.ahead(z.entry)
        if not self._entered and d > 0.0 and self._leader_too_close(others):
            self.mode, self._v_cmd = "cruise", self.v  # behind a stopped car: follow it first
            a = acceleration(self._v_cmd, *others.leader(self), self._idm_here())
            return self._speed_ref(a, dt)
        if not self._entered and d > 0.0:
            v0 = min(max(self.v, self.params.vmin), self.params.vmax)
            t0 = now_ns + int(d / max(self.v, 0.05) * NS)
            return self._ask(z, t0, v0, now_ns, others)
        ref = self._replan(now_ns, others)
        if ref is not None:
            return ref
        self.mode = "yield"
        self.yield_since_ns = now_ns
        self._v_cmd = self.v
        self.events.append(Event("no_plan", self.id, z.zone, now_ns, self.v, None))
        return self._yield(now_ns, others, dt)

    def _replan(self, now_ns: int, others: Others) -> Ref | None:
        """Inside the zone: a plan for the rest of the pass from the state the car will have
        after a short run-up to a speed the limits allow (ALGORITHM.md §8), and the run-up to
        it; None (nothing asked) if the run-up would cross a conflict point unchecked or the
        exit is near, or if the coordinator has no plan."""
        z = self.zone
        assert z is not None
        p = self.params
        self._next_replan_ns = now_ns + int(p.replan_s * NS)
        v = max(self.v, 0.0)
        v0 = min(v, p.vmax) if v >= p.vmin else min(1.5 * p.vmin, p.vmax)
        span = max(REPLAN_LEAD_S, abs(v0 - v) / REPLAN_ACCEL)
        lag = max(now_ns - self.pose_ns, 0) / NS  # the pose is this old
        into = self.path.delta(z.entry, self.front)  # [m] past the entry
        s0 = into + v * lag + 0.5 * (v + v0) * span
        if into < 0.0 or s0 >= z.length - REPLAN_REST_M:
            return None
        if any(x is not None and into < x <= s0
               for c in self.road.zones[z.zone].conflicts_of(self.path_id)
               for x in (c.s_i, c.near_i)):
            return None
        t0 = now_ns + int(span * NS)
        answer, us = others.plan(z.zone, self._query(t0, v0, s0))
        if not answer.feasible:
            return None
        self.events.append(Event("plan", self.id, z.zone, now_ns, v0, answer, us))
        self.mode = "zone"
        self._queued = self.plan = self._adopt(z, answer)
        return self._run_up(now_ns, t0, v, v0, lag)

    def _yield(self, now_ns: int, others: Others, dt: float) -> Ref | None:
        """IDM to the zone exit, short of the conflict points others have first; a plan for
        the rest of the pass asked for every `replan_s`."""
        z = self.zone
        assert z is not None
        if self.ahead(z.entry + z.length) <= 0.0:
            return self._exit(now_ns, others)
        if now_ns >= self._next_replan_ns:
            ref = self._replan(now_ns, others)
            if ref is not None:
                return ref
        others.occupy(z.zone, self)
        gap, v_lead = others.leader(self)
        hold = others.hold(z.zone, self)
        if hold is not None and self.ahead(hold) < gap:  # a stopped obstacle at the point
            gap, v_lead = max(0.0, self.ahead(hold)), 0.0
        return self._speed_ref(acceleration(self._v_cmd, gap, v_lead, self._idm_here()), dt)

    def _fallback(self, now_ns: int, others: Others) -> Ref | None:
        """Stopped (or stopping) before the entry: retry with a start from rest."""
        z = self.zone
        assert z is not None
        if now_ns < self._next_retry_ns or self.v > 0.02:
            stop = self._stop_before_entry(others)  # the car ahead may move up, or stop
            cur = self._current
            moved = cur is None or cur.stop_s is None or stop.stop_s is None or abs(
                self.path.delta(cur.stop_s, stop.stop_s)) > 0.01
            return stop if moved else None
        d = self.ahead(z.entry)
        if d <= 0.02:
            d = 0.02
        v_entry = min(1.5 * self.params.vmin, self.params.vmax)
        t_acc = 2.0 * d / v_entry  # constant acceleration from rest over d
        t_start = now_ns + int(0.1 * NS)
        t0 = t_start + int(t_acc * NS)
        answer, us = others.plan(z.zone, self._query(t0, v_entry))
        if not answer.feasible:
            self.events.append(Event("no_plan", self.id, z.zone, now_ns, v_entry, answer, us))
            self._next_retry_ns = now_ns + int(self.params.retry_s * NS)
            return None
        # the run-up now, the zone plan when the run-up reaches the entry at t0
        self.events.append(Event("plan", self.id, z.zone, now_ns, v_entry, answer, us))
        self.mode = "zone"
        self._entered = False
        self.entry_speed = v_entry
        self._queued = self.plan = self._adopt(z, answer)
        return self._release_ref(self.s, t_start, t0)

    def _cruise(self, now_ns: int, others: Others, dt: float) -> Ref | None:
        if self.mode == "cruise" and self.zone is not None:
            ref = self._approach(now_ns, others)
            if ref is not None or self.mode != "cruise":
                return ref
        gap, v_lead = others.leader(self)
        if self.params.follow is not None and self.mode == "cruise" and gap < FOLLOW_RANGE_M \
                and (self.zone is None or self.ahead(self.zone.entry) > FOLLOW_END_M):
            return self._follow_ref()
        if self.mode == "parked":
            gap = min(gap, self._park_gap())
        a = acceleration(self._v_cmd, gap, v_lead, self._idm_here())
        dip = self._dip()
        if dip is not None and gap == math.inf:
            a = max(a, -dip[3])  # a driver easing off, not IDM's hard brake at a lower v0
        return self._speed_ref(a, dt)

    def _follow_ref(self) -> Ref | None:
        """A platoon member behind its leader: its agent's own law does the following (the
        reference is renewed as it stands; None: the one in force is it)."""
        p = self.params
        assert p.follow is not None
        ref = Ref("follow", self.path_id, leader=p.follow, headway_s=p.headway_s,
                  standstill_m=p.standstill_m, speed=self._idm_here().v0)
        cur = self._current
        self._v_cmd = self.v  # IDM takes over from the car's speed if the platoon breaks
        if cur == ref:
            return None
        return ref

    def _baseline(self, now_ns: int, others: Others, dt: float) -> Ref | None:
        z = self.zone
        assert z is not None
        if not self._entered and self.ahead(z.entry) <= 0.0:
            self._entered = True
            self.events.append(Event("entry", self.id, z.zone, now_ns, self.v))
        if self._entered and self.ahead(z.entry + z.length) <= 0.0:
            self._entered = False
            return self._exit(now_ns, others)
        a = others.baseline(z.zone, self.id)
        if a is None:
            gap, v_lead = others.leader(self)
            a = acceleration(self._v_cmd, gap, v_lead, self._idm_here())
        return self._speed_ref(a, dt)

    def _speed_ref(self, a: float, dt: float) -> Ref:
        """A speed set-point: `a` integrated over dt into the commanded speed, which is re-synced
        with the car's when the two have drifted apart (after a stop, a fallback, a plan)."""
        if abs(self._v_cmd - self.v) > 0.1:
            self._v_cmd = self.v
        self._v_cmd = max(0.0, self._v_cmd + a * dt)
        return Ref("speed", self.path_id, speed=self._v_cmd, accel=a)

    def _park_gap(self) -> float:
        """Distance to the park point: the end of an open path, the staging point of a loop."""
        if not self.path.closed:
            return max(0.0, self.path.length - 0.15 - self.front)
        return max(0.0, self.ahead(self.stage_s + self.params.front_offset))
