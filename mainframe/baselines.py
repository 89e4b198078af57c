"""The paper's uncoordinated baselines (ALGORITHM.md §6): yield signs and a four-way stop.

Each is a steppable controller the experiment runner can pick for a zone instead of a
coordinator: `step(cars)` takes every car near the zone as plain state and returns an
acceleration per car. Cars drive IDM behind their real leader; a car that must wait also
sees a virtual stopped leader at its line, so it stops with its front on the line.

- Yield sign: a car on a `yield` path may pass its line only while the merging zone is empty
  and no priority car is within NEAR_PRIORITY (along its own path) of its merging-zone entry
  (the paper's rule), and only if each priority car on a path it merges into or crosses
  either gets there a time headway after its rear has cleared the point, even driving as
  fast as it can, or is far enough back to let it in: then that car follows the yielder,
  which is ahead of it at the point, as a virtual leader until it is (gap acceptance in
  time: the city's lane drop is 1 m of shallow merge, which a car starting from its line
  needs 3 s to clear; by distance alone the 50-car baseline collided there, and without
  letting in, its dropped lane starved behind the saturated belt); re-decided every step
  until the car is past the line.
- Four-way stop: one FIFO queue for the whole zone. A car joins when it enters the segment
  leading to its stop line (`queue_joins`); it must stop completely at the line; the head is
  released when it has stopped and the merging zone is empty. A released car counts as
  occupying the merging zone until it has left it, so two are never released together.
Pure: no I/O, no clock.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from functools import cache

from mainframe.idm import TESTBED, IdmParams, acceleration, desired_gap
from mainframe.roadmap import RoadMap
from mainframe.zone import Conflict, Zone, ZonePath

NEAR_PRIORITY = 0.4  # [m] a priority car this close to its merging zone blocks a yield (10 m)
STOPPED = 0.01  # [m/s] a complete stop
AT_LINE = 0.05  # [m] a car stopped this close before its line has stopped at it
PAST_LINE = 0.02  # [m] a car whose front is this far beyond its line has passed it
OVERRUN = 0.1  # [m] a yielder not let go stays held this far past its line (a late stop)


@dataclass(frozen=True, slots=True)
class ZoneCar:
    """One car as a baseline controller sees it; s is zone-local (negative before entry)."""

    id: str
    path: str
    s: float  # [m] front bumper, from this path's zone entry
    v: float  # [m/s]
    gap: float = float("inf")  # [m] net gap to the car ahead in its lane (inf: none)
    v_lead: float = 0.0  # [m/s] speed of that car
    length: float = 0.1  # [m]
    v0: float = float("inf")  # [m/s] its own desired speed, if below the controller's


def in_merging_zone(car: ZoneCar, zp: ZonePath) -> bool:
    """Whether any part of the car is inside its path's merging zone."""
    a, b = zp.merging_zone
    return b > a and car.s > a and car.s - car.length < b


def limited(idm: IdmParams, zp: ZonePath, s: float, v0: float = float("inf")) -> IdmParams:
    """`idm` with its desired speed lowered to a speed limit the front is on (zone-local s)
    — a driver obeys the sign when passing it, brakes there — or to the car's own `v0`."""
    top = min((lim for sa, sb, lim in zp.speed_limits if sa <= s <= sb), default=v0)
    top = min(top, v0)
    return replace(idm, v0=top) if top < idm.v0 else idm


def _follow(car: ZoneCar, zp: ZonePath, idm: IdmParams) -> float:
    return acceleration(car.v, car.gap, car.v_lead, limited(idm, zp, car.s, car.v0))


def _hold(car: ZoneCar, zp: ZonePath, line: float, idm: IdmParams) -> float:
    """Follow the real leader and a stopped one whose rear is s0 beyond the line."""
    return min(_follow(car, zp, idm), acceleration(car.v, line + idm.s0 - car.s, 0.0, idm))


@cache
def _free_run(idm: IdmParams, v0: float, dt: float = 0.01, horizon: float = 60.0
              ) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """IDM on a free road from standstill up to `v0`: (speeds, distances) every `dt` — the
    table a yielder's time to clear a point is read from."""
    p = replace(idm, v0=v0)
    v = x = 0.0
    vs, xs = [0.0], [0.0]
    for _ in range(int(horizon / dt)):
        v += acceleration(v, p=p) * dt
        x += v * dt
        vs.append(v)
        xs.append(x)
    return tuple(vs), tuple(xs)


def time_to_clear(d: float, v: float, idm: IdmParams, v0: float, dt: float = 0.01) -> float:
    """Time [s] for a car at speed `v` to drive `d` on a free road, accelerating as IDM does
    (smoothly, up to `v0`): a yielder's own pace, not its fastest."""
    if d <= 0.0:
        return 0.0
    v0 = min(v0, idm.v0)
    if v >= v0 * 0.999:
        return d / max(v, 1e-9)
    vs, xs = _free_run(idm, v0, dt)
    k = bisect.bisect_left(vs, v)
    k_end = bisect.bisect_left(xs, xs[k] + d)
    if k_end >= len(xs):
        return (len(xs) - k) * dt + (xs[k] + d - xs[-1]) / max(vs[-1], 1e-9)
    return (k_end - k) * dt


def fastest_arrival(d: float, v: float, a: float, vmax: float) -> float:
    """Least time [s] to drive `d` from speed `v`: full acceleration `a` up to `vmax`."""
    if d <= 0.0:
        return 0.0
    v = min(max(v, 0.0), vmax)
    d_acc = (vmax * vmax - v * v) / (2.0 * a)
    if d <= d_acc:
        return (math.sqrt(v * v + 2.0 * a * d) - v) / a
    return (vmax - v) / a + (d - d_acc) / vmax


def _check(zone: Zone, cars: Sequence[ZoneCar]) -> None:
    for c in cars:
        if c.path not in zone.paths:
            raise ValueError(f"car {c.id} is on path {c.path}, which is not in zone {zone.id}")


class YieldSign:
    """Yield lines on the zone's `yield` paths; priority paths just drive.

    Only cars on paths that conflict with the yielding car's path (in this zone) can keep it
    waiting; a car waiting at its own line never counts as inside the merging zone, so two
    yield lines cannot block each other for ever.
    """

    def __init__(self, zone: Zone, idm: IdmParams = TESTBED,
                 near: float = NEAR_PRIORITY) -> None:
        self.zone, self.idm, self.near = zone, idm, near
        self.rivals = {p: {c.path_j for c in zone.conflicts_of(p)} for p in zone.paths}
        self.let_go: set[str] = set()  # yielders this controller let past their line
        # where each yield path meets each priority path it merges into or crosses
        self.meets: dict[tuple[str, str], list[tuple[float, float]]] = {}
        for p, zp in zone.paths.items():
            if zp.sign != "yield":
                continue
            for c in zone.conflicts_of(p):
                if c.kind != "diverge" and zone.paths[c.path_j].priority:
                    self.meets.setdefault((p, c.path_j), []).append((c.s_i, c.s_j))
        # pairs of paths in one lane into the zone: their first meeting is where they part
        self.one_lane: dict[tuple[str, str], tuple[float, float]] = {}
        for p in zone.paths:
            first: dict[str, Conflict] = {}
            for c in sorted(zone.conflicts_of(p), key=lambda c: c.s_i):
                first.setdefault(c.path_j, c)
            self.one_lane.update({(p, q): (c.s_i, c.s_j) for q, c in first.items()
                                  if c.kind == "diverge"})

    def may_go(self, car: ZoneCar, cars: Sequence[ZoneCar]) -> bool:
        """The merging zone is empty, no priority car is about to enter it, and no rival
        yielding at its own line is nearer to it (the nearer goes first: two yield lines
        whose paths cross, both clear, would otherwise let both cars go in one step)."""
        mine = self.zone.paths[car.path]
        turn = (mine.stop_line or 0.0) - car.s, car.id
        for other in cars:
            if other.id == car.id or other.path not in self.rivals[car.path] \
                    or self._queued_behind(car, other):
                continue
            zp = self.zone.paths[other.path]
            held = self._waiting(other, zp)
            if in_merging_zone(other, zp) and not held:
                return False
            if zp.priority and zp.merging_zone[0] - self.near <= other.s <= zp.merging_zone[0]:
                return False
            if not self._clears(car, other, self.meets.get((car.path, other.path), ())):
                return False
            if held and zp.sign == "yield" and other.s >= (zp.stop_line or 0.0) - self.near \
                    and ((zp.stop_line or 0.0) - other.s, other.id) < turn:
                return False
        return True

    def _clears(self, car: ZoneCar, other: ZoneCar, meets: Sequence[tuple[float, float]]
                ) -> bool:
        """`car`, setting off now at its own pace, has its rear past each point where it
        meets `other`'s path a time headway before `other` could be there at the earliest."""
        idm = self.idm
        mine = self.zone.paths[car.path]
        own_top = min(car.v0, min((lim for _, _, lim in mine.speed_limits), default=idm.v0))
        for s_me, s_them in meets:
            if other.s - other.length > s_them:
                continue  # gone by
            d = s_me + car.length - car.s
            t_me = time_to_clear(d, car.v, idm, own_top)
            if car.gap < d + idm.s0:  # its leader must move up first
                t_me = max(t_me, (d + idm.s0 - car.gap) / max(car.v_lead, 1e-3))
            top = max(other.v, min(other.v0, idm.v0))
            if fastest_arrival(s_them - other.s, other.v, idm.a, top) >= t_me + idm.time_headway:
                continue  # it gets there after, whatever it does
            behind = (s_them - other.s) - (s_me - car.s) - car.length
            if behind < desired_gap(other.v, other.v, idm):
                return False  # too near to let it in without braking hard
        return True

    def _let_in(self, cars: Sequence[ZoneCar], out: dict[str, float]) -> None:
        """Priority cars behind a yielder that was let go follow it to the point where they
        meet (a virtual leader that far ahead of them), until it is in their lane."""
        for y in cars:
            if y.id not in self.let_go:
                continue
            for o in cars:
                for s_me, s_them in self.meets.get((y.path, o.path), ()):
                    ahead_y, ahead_o = s_me - y.s, s_them - o.s
                    if ahead_o <= 0.0 or ahead_y + y.length <= 0.0 or ahead_o <= ahead_y:
                        continue  # at or past the point, the yielder in its lane, or behind
                    gap = ahead_o - ahead_y - y.length
                    zp = self.zone.paths[o.path]
                    out[o.id] = min(out[o.id], acceleration(
                        o.v, gap, y.v, limited(self.idm, zp, o.s, o.v0)))

    def _queued_behind(self, car: ZoneCar, other: ZoneCar) -> bool:
        """`other` is behind `car` in the lane they share into the zone: it waits for `car`
        and must not hold it up (the beltway's passing route yields at the passing zone's
        entry, in one lane with the belt's cars queued behind it: it stood for good)."""
        part = self.one_lane.get((car.path, other.path))
        return part is not None and car.s <= part[0] and part[1] - other.s > part[0] - car.s

    def _waiting(self, car: ZoneCar, zp: ZonePath) -> bool:
        """`car` is held at its yield line: before it, or a little past it unless it was let
        go (a late stop: in the 50-car baseline city a yielder let go, then held again, braked
        34 mm past its line and, taken for gone, drove on into the lane it yielded to)."""
        if zp.sign != "yield" or zp.stop_line is None:
            return False
        past = car.s - zp.stop_line
        return past <= PAST_LINE or (past <= OVERRUN and car.id not in self.let_go)

    def step(self, cars: Sequence[ZoneCar]) -> dict[str, float]:
        _check(self.zone, cars)
        # a car out of the controller's sight, or before its line again (a lap), is done
        self.let_go &= {c.id for c in cars
                        if c.s > (self.zone.paths[c.path].stop_line or 0.0) - self.near}
        out: dict[str, float] = {}
        for car in cars:
            zp = self.zone.paths[car.path]
            if not self._waiting(car, zp):
                out[car.id] = _follow(car, zp, self.idm)
            elif self.may_go(car, cars):
                self.let_go.add(car.id)
                out[car.id] = _follow(car, zp, self.idm)
            else:  # held again: what it was let go for no longer holds
                self.let_go.discard(car.id)
                out[car.id] = _hold(car, zp, zp.stop_line or 0.0, self.idm)
        self._let_in(cars, out)
        return out


@dataclass(slots=True)
class FourWayState:
    queue: list[str] = field(default_factory=list)  # waiting cars, first come first
    stopped: set[str] = field(default_factory=set)  # queued cars that stopped at their line
    released: set[str] = field(default_factory=set)  # let through, not yet out of the zone
    order: list[str] = field(default_factory=list)  # every release so far, in order


class FourWayStop:
    """All-way stop with one global first-in-first-out queue."""

    def __init__(self, zone: Zone, idm: IdmParams = TESTBED,
                 join: Mapping[str, float] | None = None) -> None:
        self.zone, self.idm = zone, idm
        self.join = dict(join) if join is not None else {p: 0.0 for p in zone.paths}
        self.state = FourWayState()

    def step(self, cars: Sequence[ZoneCar]) -> dict[str, float]:
        _check(self.zone, cars)
        st = self.state
        zps = [self.zone.paths[c.path] for c in cars]
        here = {c.id for c in cars}
        st.queue = [c for c in st.queue if c in here]
        st.stopped &= here
        st.released = {c.id for c, zp in zip(cars, zps, strict=True)
                       if c.id in st.released and c.s - c.length <= zp.merging_zone[1]}
        joining: list[tuple[float, str]] = []
        for c, zp in zip(cars, zps, strict=True):
            line = zp.stop_line
            if zp.sign != "stop" or line is None:
                continue
            if c.id in st.queue:
                # a late stop past the line is a stop: a car held there never crosses it
                if c.v <= STOPPED and line - AT_LINE <= c.s <= line + OVERRUN:
                    st.stopped.add(c.id)
            elif c.id not in st.released and self.join.get(c.path, 0.0) <= c.s <= line + PAST_LINE:
                joining.append((line - c.s, c.id))
        st.queue += [cid for _, cid in sorted(joining)]
        # queued cars wait at their lines: even one that overshot a little is not crossing
        busy = bool(st.released) or any(in_merging_zone(c, zp) and c.id not in st.queue
                                        for c, zp in zip(cars, zps, strict=True))
        if st.queue and st.queue[0] in st.stopped and not busy:
            head = st.queue.pop(0)
            st.stopped.discard(head)
            st.released.add(head)
            st.order.append(head)
        out: dict[str, float] = {}
        for c, zp in zip(cars, zps, strict=True):
            if c.id in st.queue and zp.stop_line is not None:
                out[c.id] = _hold(c, zp, zp.stop_line, self.idm)
            else:
                out[c.id] = _follow(c, zp, self.idm)
        return out


Baseline = YieldSign | FourWayStop


def queue_joins(roadmap: RoadMap, zone: Zone) -> dict[str, float]:
    """Zone-local s where each stop path's car joins the queue: the start of the segment that
    holds its stop line, or the zone entry if that segment begins before the zone."""
    out: dict[str, float] = {}
    for pid, zp in zone.paths.items():
        if zp.sign != "stop" or zp.stop_line is None:
            continue
        p = roadmap.paths[pid]
        line = zp.entry_s + zp.stop_line
        k = p.index(line - 1e-9)
        into = p.wrap(line) - p.starts[k]
        out[pid] = max(0.0, zp.stop_line - into)
    return out


def baseline_for(roadmap: RoadMap, zone: Zone, idm: IdmParams = TESTBED) -> Baseline:
    """The map's baseline for a zone: a four-way stop if any path has a stop sign, else yield."""
    if any(zp.sign == "stop" for zp in zone.paths.values()):
        return FourWayStop(zone, idm, queue_joins(roadmap, zone))
    return YieldSign(zone, idm)
