"""Conflict points computed from a map's geometry, and the control zones built on them.

Two paths relate in two ways: they meet at points (exact segment–segment intersections of
lines and arcs) and they share stretches (coincident geometry driven in the same direction,
whether declared as one segment or as two that overlap). A shared stretch begins with a merge
if both paths arrive from elsewhere and ends with a diverge if both go on elsewhere; points
at those ends (the tangent touch where a lane joins another) belong to the merge or diverge,
not to a crossing. Nothing here is typed in by hand: the map declares only which paths form a
zone and where it begins and ends. Pure: no I/O.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import NoReturn

from mainframe.roadmap import JOINT_TOL, TWO_PI, Path, Segment
from mainframe.zone import Conflict, ConflictKind, Sign, Zone, ZoneKind, ZonePath
from minicity.errors import InputError

EPS = 1e-7  # [m] slack at segment ends when intersecting
GEOM_TOL = 1e-6  # [m] a line or circle this near a circle touches it
COINCIDE_TOL = 1e-4  # [m] lines / circles this near each other are the same lane
SAME_POINT = 5e-3  # [m] meetings this near (along both paths) are one conflict point
CLEARANCE = 0.15  # [m] centre-line distance below which two cars (≈0.08 m wide) may touch
WALK_STEP = 0.01  # [m] step when measuring how far a merging zone reaches
WALK_MAX = 3.0  # [m] a merging zone reaches at most this far from its conflict point


@dataclass(frozen=True, slots=True)
class Meeting:
    """Two paths touch at a point without sharing a stretch there."""

    s_a: float  # [m] arc length on path a
    s_b: float  # [m] arc length on path b
    x: float  # [m]
    y: float  # [m]


@dataclass(frozen=True, slots=True)
class Shared:
    """A stretch both paths drive in the same direction."""

    s_a: float  # [m] where it starts on path a
    s_b: float  # [m] where it starts on path b
    length: float  # [m]
    merge: bool  # both paths arrive from elsewhere
    diverge: bool  # both paths go on elsewhere


@dataclass(frozen=True, slots=True)
class Relation:
    a: str
    b: str
    meetings: tuple[Meeting, ...]
    shared: tuple[Shared, ...]


@dataclass(frozen=True, slots=True)
class Event:
    """One conflict point between two paths, in whole-path arc lengths."""

    kind: ConflictKind
    s_a: float  # [m]
    s_b: float  # [m]
    x: float  # [m]
    y: float  # [m]


# ---- segment against segment ---------------------------------------------------------------

# (t_a, t_b) local arc lengths of a touching point; (t_a, t_b, length, same direction) of an
# overlap
_Points = list[tuple[float, float]]
_Overlaps = list[tuple[float, float, float, bool]]


def _on_arc(seg: Segment, x: float, y: float) -> float | None:
    """Local arc length of a point on seg's circle, or None if it lies off the arc."""
    ang = (seg.turn * (math.atan2(y - seg.cy, x - seg.cx) - seg.phi0)) % TWO_PI
    t = ang * seg.radius
    if t <= seg.length + EPS:
        return min(t, seg.length)
    if (TWO_PI - ang) * seg.radius <= EPS:
        return 0.0
    return None


def _line_line(a: Segment, b: Segment) -> tuple[_Points, _Overlaps]:
    den = a.cos0 * b.sin0 - a.sin0 * b.cos0
    wx, wy = b.x - a.x, b.y - a.y
    if abs(den) < 1e-9:  # parallel: the same lane or none
        if abs(a.cos0 * wy - a.sin0 * wx) > COINCIDE_TOL:
            return [], []
        dot = a.cos0 * b.cos0 + a.sin0 * b.sin0
        tb0 = wx * a.cos0 + wy * a.sin0
        tb1 = tb0 + dot * b.length
        lo, hi = max(0.0, min(tb0, tb1)), min(a.length, max(tb0, tb1))
        if hi - lo > COINCIDE_TOL:
            return [], [(lo, (lo - tb0) * dot, hi - lo, dot > 0.0)]
        if hi - lo >= -EPS:
            return [(lo, min(max((lo - tb0) * dot, 0.0), b.length))], []
        return [], []
    t = (wx * b.sin0 - wy * b.cos0) / den
    u = (wx * a.sin0 - wy * a.cos0) / den
    if -EPS <= t <= a.length + EPS and -EPS <= u <= b.length + EPS:
        return [(min(max(t, 0.0), a.length), min(max(u, 0.0), b.length))], []
    return [], []


def _line_arc(a: Segment, b: Segment) -> _Points:
    fx, fy = a.x - b.cx, a.y - b.cy
    fd = fx * a.cos0 + fy * a.sin0
    dist = abs(fy * a.cos0 - fx * a.sin0)  # centre to the line
    r = b.radius
    if dist > r + GEOM_TOL:
        return []
    if abs(dist - r) <= GEOM_TOL:
        roots = [-fd]
    else:
        h = math.sqrt(r * r - dist * dist)
        roots = [-fd - h, -fd + h]
    out: _Points = []
    for t in roots:
        if -EPS <= t <= a.length + EPS:
            t = min(max(t, 0.0), a.length)
            p = a.pose_at(t)
            u = _on_arc(b, p.x, p.y)
            if u is not None:
                out.append((t, u))
    return out


def _arc_arc(a: Segment, b: Segment) -> tuple[_Points, _Overlaps]:
    dx, dy = b.cx - a.cx, b.cy - a.cy
    d = math.hypot(dx, dy)
    ra, rb = a.radius, b.radius
    if d <= COINCIDE_TOL:
        if abs(ra - rb) > COINCIDE_TOL:
            return [], []
        return _same_circle(a, b)
    if d > ra + rb + GEOM_TOL or d < abs(ra - rb) - GEOM_TOL:
        return [], []
    m = (d * d + ra * ra - rb * rb) / (2.0 * d)
    h = math.sqrt(max(ra * ra - m * m, 0.0))
    ex, ey = dx / d, dy / d
    mx, my = a.cx + m * ex, a.cy + m * ey
    if h <= GEOM_TOL:
        cands = [(mx, my)]
    else:
        cands = [(mx - h * ey, my + h * ex), (mx + h * ey, my - h * ex)]
    out: _Points = []
    for x, y in cands:
        ta, tb = _on_arc(a, x, y), _on_arc(b, x, y)
        if ta is not None and tb is not None:
            out.append((ta, tb))
    return out, []


def _same_circle(a: Segment, b: Segment) -> tuple[_Points, _Overlaps]:
    """Two arcs of one circle: overlaps (in either direction) and end-to-end touches."""
    r = a.radius
    wa, wb = a.length / r, b.length / r
    delta = (a.turn * (b.phi0 - a.phi0)) % TWO_PI  # b's start in a's angle coordinate
    same = a.turn == b.turn
    points: _Points = []
    overlaps: _Overlaps = []
    for shift in (delta - TWO_PI, delta, delta + TWO_PI):
        b_lo, b_hi = (shift, shift + wb) if same else (shift - wb, shift)
        lo, hi = max(0.0, b_lo), min(wa, b_hi)
        tb = (lo - shift) * r if same else (shift - lo) * r
        if (hi - lo) * r > COINCIDE_TOL:
            overlaps.append((lo * r, tb, (hi - lo) * r, same))
        elif (hi - lo) * r >= -EPS:
            points.append((lo * r, min(max(tb, 0.0), b.length)))
    return points, overlaps


def _segment_pair(a: Segment, b: Segment) -> tuple[_Points, _Overlaps]:
    if not a.is_arc and not b.is_arc:
        return _line_line(a, b)
    if not a.is_arc:
        return _line_arc(a, b), []
    if not b.is_arc:
        return [(ta, tb) for tb, ta in _line_arc(b, a)], []
    return _arc_arc(a, b)


# ---- path against path -----------------------------------------------------------------------


def _near(p: Path, s1: float, s2: float, tol: float) -> bool:
    return abs(p.delta(s1, s2)) <= tol


def _chain(a: Path, b: Path, pieces: list[tuple[float, float, float]]) -> list[list[float]]:
    """Join overlap pieces (s_a, s_b, length) that continue each other into maximal stretches.

    Pieces come from disjoint segment pairs, so along a they never overlap, only abut.
    """
    pieces.sort()
    out: list[list[float]] = []
    for sa, sb, ln in pieces:
        if out and _continues(a, b, out[-1], sa, sb):
            out[-1][2] += ln
        else:
            out.append([sa, sb, ln])
    if a.closed and len(out) > 1 and _continues(a, b, out[-1], out[0][0], out[0][1]):
        out[-1][2] += out.pop(0)[2]  # a stretch across the closed path's origin
    return out


def _continues(a: Path, b: Path, last: list[float], sa: float, sb: float) -> bool:
    return (_near(a, last[0] + last[2], sa, SAME_POINT)
            and _near(b, last[1] + last[2], sb, SAME_POINT))


def _on_stretch(a: Path, b: Path, stretch: list[float], sa: float, sb: float) -> bool:
    """Whether the point (sa on a, sb on b) lies on a shared stretch (ends included)."""
    sa0, sb0, ln = stretch
    da = sa - sa0
    if a.closed:
        da %= a.length
        if da > a.length - SAME_POINT:
            da -= a.length
    return -SAME_POINT <= da <= ln + SAME_POINT and _near(b, sb0 + da, sb, SAME_POINT)


def relate(a: Path, b: Path) -> Relation:
    """Every meeting point and shared stretch of two different paths.

    Raises ValueError if they overlap in opposite directions (a lane is one-way).
    """
    raw: list[tuple[float, float]] = []
    pieces: list[tuple[float, float, float]] = []
    for sa0, sega in zip(a.starts, a.segments, strict=True):
        for sb0, segb in zip(b.starts, b.segments, strict=True):
            points, overlaps = _segment_pair(sega, segb)
            raw.extend((sa0 + ta, sb0 + tb) for ta, tb in points)
            for ta, tb, ln, same in overlaps:
                if not same:
                    p = sega.pose_at(ta + ln / 2.0)
                    raise ValueError(f"paths {a.id} and {b.id} drive the same lane in "
                                     f"opposite directions near ({p.x:.3f}, {p.y:.3f})")
                pieces.append((sa0 + ta, sb0 + tb, ln))
    shared: list[Shared] = []
    stretches = _chain(a, b, pieces)
    for sa, sb, ln in stretches:
        ea, eb = sa + ln, sb + ln
        merge = (a.closed or sa > EPS) and (b.closed or sb > EPS)
        diverge = (a.closed or ea < a.length - EPS) and (b.closed or eb < b.length - EPS)
        if ln >= a.length - EPS and a.closed:  # the same loop: nothing joins or splits
            merge = diverge = False
        shared.append(Shared(a.wrap(sa), b.wrap(sb), ln, merge, diverge))
    meetings: list[Meeting] = []
    for sa, sb in sorted(raw):
        if any(_on_stretch(a, b, st, sa, sb) for st in stretches):
            continue  # the touch where a shared stretch begins or ends, or a joint inside it
        if any(_near(a, sa, m.s_a, SAME_POINT) and _near(b, sb, m.s_b, SAME_POINT)
               for m in meetings):
            continue  # found twice: at a joint of segments, or a near-tangent double root
        p = a.pose(sa)
        meetings.append(Meeting(a.wrap(sa), b.wrap(sb), p.x, p.y))
    return Relation(a.id, b.id, tuple(meetings), tuple(shared))


def events(rel: Relation, a: Path, b: Path) -> list[Event]:
    """The relation as conflict points: crossings, merges, diverges."""
    out = [Event("cross", m.s_a, m.s_b, m.x, m.y) for m in rel.meetings]
    for sh in rel.shared:
        if sh.merge:
            p = a.pose(sh.s_a)
            out.append(Event("merge", sh.s_a, sh.s_b, p.x, p.y))
        if sh.diverge:
            p = a.pose(sh.s_a + sh.length)
            out.append(Event("diverge", a.wrap(sh.s_a + sh.length), b.wrap(sh.s_b + sh.length),
                             p.x, p.y))
    return out


# ---- control zones -----------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class ZonePathSpec:
    """A zone's stretch of one path as a map declares it; conflicts are computed.

    Entry: `entry` (path s) or `entry_before_conflict` (distance before the path's first
    conflict with another path of the zone, counted from the path's start). Exit: `exit` (path
    s), `length` (S) or `exit_after_conflict` (distance past its last conflict with another
    path of the zone).
    `merging_zone` and `stop_line` are zone-local; by default the merging zone reaches from
    where this path first comes within CLEARANCE of a conflicting path to where it is clear
    again, and the stop / yield line is at its start.
    """

    path: str
    entry: float | None = None  # [m]
    entry_before_conflict: float | None = None  # [m]
    exit: float | None = None  # [m]
    length: float | None = None  # [m]
    exit_after_conflict: float | None = None  # [m]
    merging_zone: tuple[float, float] | None = None  # [m]
    sign: Sign = "none"
    stop_line: float | None = None  # [m]
    priority: bool = False


@dataclass(frozen=True, slots=True)
class ZoneSpec:
    """A declared zone. `at` (a point) and `within` [m]: only the conflicts this near it
    place the entries and exits (`entry_before_conflict`, `exit_after_conflict`) — two
    routes of a city meet in several places, each its own zone."""

    id: str
    paths: tuple[ZonePathSpec, ...]
    kind: ZoneKind = "other"
    at: tuple[float, float] | None = None  # [m]
    within: float = 1.0  # [m]


def build_zones(paths: Mapping[str, Path], specs: Sequence[ZoneSpec],
                source: str = "<memory>") -> dict[str, Zone]:
    """Resolve each declared zone against the geometry; a bad declaration is an InputError."""
    cache: dict[tuple[str, str], list[Event]] = {}
    zones = {spec.id: _ZoneBuilder(spec, paths, cache, source).build() for spec in specs}
    _no_overlap(paths, zones, source)
    return zones


def _no_overlap(paths: Mapping[str, Path], zones: Mapping[str, Zone], source: str) -> None:
    """Two zones on one path must not overlap: a car is in one zone (one plan) at a time."""
    by_path: dict[str, list[tuple[float, float, str]]] = {}
    for z in zones.values():
        for pid, zp in z.paths.items():
            by_path.setdefault(pid, []).append((zp.entry_s, zp.length, z.id))
    for pid, spans in by_path.items():
        p = paths[pid]
        laps = (-p.length, 0.0, p.length) if p.closed else (0.0,)
        for k, (ea, la, za) in enumerate(spans):
            for eb, lb, zb in spans[k + 1:]:
                if any(max(ea, eb + lap) < min(ea + la, eb + lap + lb) - JOINT_TOL
                       for lap in laps):
                    raise InputError(source, f"zones.{zb}.paths.{pid}",
                                     f"overlaps zone {za} on path {pid} (a car is in one "
                                     "zone at a time)")


class _ZoneBuilder:
    """One zone: entries and lengths, conflicts inside, merging zones, lines."""

    def __init__(self, spec: ZoneSpec, paths: Mapping[str, Path],
                 cache: dict[tuple[str, str], list[Event]], source: str) -> None:
        self.spec, self.paths, self.cache, self.source = spec, paths, cache, source
        self.relations: dict[tuple[str, str], Relation] = {}
        self.order = [p.path for p in spec.paths]
        for ps in spec.paths:
            if ps.path not in paths:
                self.fail(ps.path, "", f"unknown path {ps.path!r}")

    def fail(self, pid: str, key: str, reason: str) -> NoReturn:
        where = f"zones.{self.spec.id}.paths.{pid}" + (f".{key}" if key else "")
        raise InputError(self.source, where, reason)

    def pair_events(self, pa: str, pb: str) -> list[Event]:
        if (pa, pb) not in self.cache:
            a, b = self.paths[pa], self.paths[pb]
            try:
                self.cache[(pa, pb)] = events(relate(a, b), a, b)
            except ValueError as exc:
                raise InputError(self.source, f"paths.{pa}", str(exc)) from exc
        return self.cache[(pa, pb)]

    def build(self) -> Zone:
        pairs = [(pa, pb) for i, pa in enumerate(self.order) for pb in self.order[i + 1:]]
        evs = {(pa, pb): self.pair_events(pa, pb) for pa, pb in pairs}
        own: dict[str, list[float]] = {pid: [] for pid in self.order}
        at = self.spec.at
        for (pa, pb), lst in evs.items():
            for e in lst:
                if at is None or math.hypot(e.x - at[0], e.y - at[1]) <= self.spec.within:
                    own[pa].append(e.s_a)
                    own[pb].append(e.s_b)
        spans = {ps.path: self.span(ps, own[ps.path]) for ps in self.spec.paths}
        found: list[Conflict] = []
        for (pa, pb), lst in evs.items():
            for e in lst:
                la, lb = self.local(pa, spans[pa], e.s_a), self.local(pb, spans[pb], e.s_b)
                if la is not None and lb is not None:
                    found.append(Conflict("", e.kind, pa, la, pb, lb, e.x, e.y))
                elif (la is None) != (lb is None) and e.kind != "diverge":
                    inside, outside = (pa, pb) if la is not None else (pb, pa)
                    self.fail(outside, "", f"the {e.kind} with {inside} at ({e.x:.3f}, "
                              f"{e.y:.3f}) is inside the zone on {inside} but not on {outside}")
            found.extend(self.shared_at_entry(pa, pb, spans, found))
        self.no_head_on(found)
        found.sort(key=lambda c: (self.order.index(c.path_i), c.s_i))
        out = tuple(replace(c, node=f"n{i + 1}", near_i=self.near(c.path_i, c.s_i, c.path_j,
                                                                   c.kind, spans),
                            near_j=self.near(c.path_j, c.s_j, c.path_i, c.kind, spans),
                            clear_i=self.clear(c.path_i, c.s_i, c.path_j, c.kind, spans),
                            clear_j=self.clear(c.path_j, c.s_j, c.path_i, c.kind, spans))
                    for i, c in enumerate(found))
        zpaths = {ps.path: self.zone_path(ps, spans, out) for ps in self.spec.paths}
        return Zone(self.spec.id, zpaths, out, self.spec.kind)

    def no_head_on(self, found: list[Conflict]) -> None:
        """Refuse two paths that cross twice, near each other (2 × CLEARANCE) and in opposite
        orders: between the points their cars drive at each other, and a plan orders each
        point alone (it may let one car through first at one point and the other at the
        next: the city's first four-ways did). Crossings far apart are two encounters."""
        crosses = [c for c in found if c.kind == "cross"]
        for k, c in enumerate(crosses):
            for d in crosses[k + 1:]:
                if ({c.path_i, c.path_j} == {d.path_i, d.path_j}
                        and math.hypot(c.x - d.x, c.y - d.y) < 2.0 * CLEARANCE
                        and (c.s_i - _s_on(d, c.path_i)) * (c.s_j - _s_on(d, c.path_j)) < 0.0):
                    self.fail(c.path_i, "", f"meets {c.path_j} head-on: they cross at "
                              f"({c.x:.3f}, {c.y:.3f}) and ({d.x:.3f}, {d.y:.3f}) in opposite "
                              "orders (widen the turns so that they pass or cross once)")

    def shared_at_entry(self, pa: str, pb: str, spans: dict[str, tuple[float, float]],
                        found: list[Conflict]) -> list[Conflict]:
        """Two paths that enter the zone already in one lane (they merged before it, in
        another zone) meet where the later of them enters: a merge there, so the coordinator
        orders them and keeps their rear-end gap — without it neither sees the other."""
        a, b = self.paths[pa], self.paths[pb]
        if any({c.path_i, c.path_j} == {pa, pb} for c in found):
            return []  # they meet inside (a diverge keeps their gap until they are clear)
        out = []
        for sh in self.relation(pa, pb).shared:
            oa = (spans[pa][0] - sh.s_a) % a.length if a.closed else spans[pa][0] - sh.s_a
            ob = (spans[pb][0] - sh.s_b) % b.length if b.closed else spans[pb][0] - sh.s_b
            o = max(oa, ob)
            if not (-SAME_POINT <= min(oa, ob) and o < sh.length - SAME_POINT):
                continue  # the stretch does not reach both entries
            la, lb = o - oa, o - ob
            if la > spans[pa][1] or lb > spans[pb][1]:
                continue
            pose = a.pose(a.wrap(sh.s_a + o))
            out.append(Conflict("", "merge", pa, max(la, 0.0), pb, max(lb, 0.0),
                                pose.x, pose.y))
        return out

    def relation(self, pa: str, pb: str) -> Relation:
        if (pa, pb) not in self.relations:
            self.relations[(pa, pb)] = relate(self.paths[pa], self.paths[pb])
        return self.relations[(pa, pb)]

    def span(self, ps: ZonePathSpec, own: list[float]) -> tuple[float, float]:
        """(entry s, S) of one path."""
        p = self.paths[ps.path]
        if ps.entry is not None:
            entry = ps.entry
        else:
            d = ps.entry_before_conflict
            assert d is not None
            if not own:
                self.fail(ps.path, "entry_before_conflict",
                          "the path meets no other path of the zone")
            entry = min(own) - d
            if entry < 0.0 and not p.closed:
                self.fail(ps.path, "entry_before_conflict", f"{d} m before the first conflict "
                          f"(s = {min(own):.3f} m) is before the path's start")
            entry = p.wrap(entry)
        if entry < 0.0:
            self.fail(ps.path, "entry", f"{entry} m: must not be negative")
        if entry >= p.length:
            self.fail(ps.path, "entry",
                      f"{entry:.3f} m is beyond the path's length {p.length:.3f} m")
        if ps.length is not None:
            length = ps.length
        elif ps.exit is not None:
            length = (ps.exit - entry) % p.length if p.closed else ps.exit - entry
        else:
            d = ps.exit_after_conflict
            assert d is not None
            local = [(s - entry) % p.length if p.closed else s - entry for s in own]
            local = [x for x in local if x >= 0.0]
            if not local:
                self.fail(ps.path, "exit_after_conflict", "no conflict after the zone entry")
            length = max(local) + d
        key = next(k for k in ("length", "exit", "exit_after_conflict")
                   if getattr(ps, k) is not None)
        if not length > 0.0:
            self.fail(ps.path, key, "the zone exit must come after its entry")
        limit = p.length if p.closed else p.length - entry
        if length > limit + JOINT_TOL:
            self.fail(ps.path, key, f"the zone ends {entry + length:.3f} m along a path "
                      f"{p.length:.3f} m long")
        return entry, length

    def local(self, pid: str, span: tuple[float, float], s: float) -> float | None:
        """Zone-local s of a whole-path s, or None if it lies outside the zone."""
        p = self.paths[pid]
        entry, length = span
        x = (s - entry) % p.length if p.closed else s - entry
        if p.closed and x > p.length - SAME_POINT:
            x -= p.length
        if -SAME_POINT <= x <= length + SAME_POINT:
            return min(max(x, 0.0), length)
        return None

    def zone_path(self, ps: ZonePathSpec, spans: dict[str, tuple[float, float]],
                  conflicts: tuple[Conflict, ...]) -> ZonePath:
        entry, length = spans[ps.path]
        if ps.merging_zone is not None:
            mz = ps.merging_zone
            if not 0.0 <= mz[0] < mz[1] <= length + JOINT_TOL:
                self.fail(ps.path, "merging_zone",
                          f"[{mz[0]}, {mz[1]}] must be an interval inside [0, {length:.3f}]")
        else:
            mz = self.reach(ps.path, spans, conflicts)
        stop = ps.stop_line
        if ps.sign == "none":
            if stop is not None:
                self.fail(ps.path, "stop_line", "a stop line needs a sign (yield or stop)")
        elif stop is None:
            stop = mz[0]
        elif not 0.0 <= stop <= length:
            self.fail(ps.path, "stop_line", f"{stop} m is outside the zone [0, {length:.3f}]")
        return ZonePath(ps.path, entry, length, (mz[0], mz[1]), ps.sign, stop, ps.priority,
                        _local_limits(self.paths[ps.path], entry, length))

    def near(self, pid: str, s: float, other: str, kind: str,
             spans: dict[str, tuple[float, float]]) -> float | None:
        """Zone-local s where `pid`, coming to its point at s, first gets within CLEARANCE
        of `other` (None for a diverge: the paths are one before it)."""
        if kind == "diverge":
            return None
        entry, length = spans[pid]
        return _walk(_distance_along(self.paths[pid], entry, self.paths[other]), s, -1.0, length)

    def clear(self, pid: str, s: float, other: str, kind: str,
              spans: dict[str, tuple[float, float]]) -> float | None:
        """Zone-local s where `pid`, leaving a diverge at s, is first CLEARANCE away from
        `other` (None for a cross or a merge)."""
        if kind != "diverge":
            return None
        entry, length = spans[pid]
        return _walk(_distance_along(self.paths[pid], entry, self.paths[other]), s, 1.0, length)

    def reach(self, pid: str, spans: dict[str, tuple[float, float]],
              conflicts: tuple[Conflict, ...]) -> tuple[float, float]:
        """Default merging zone: where the path is within CLEARANCE of a conflicting path."""
        p = self.paths[pid]
        entry, length = spans[pid]
        lo, hi = math.inf, -math.inf
        for c in conflicts:
            if pid not in (c.path_i, c.path_j):
                continue
            s, near, other = (c.s_i, c.near_i, c.path_j) if c.path_i == pid else (
                c.s_j, c.near_j, c.path_i)
            dist = _distance_along(p, entry, self.paths[other])
            back = near if near is not None else s - CLEARANCE
            ahead = _walk(dist, s, 1.0, length) if c.kind != "merge" else s + CLEARANCE
            lo, hi = min(lo, back), max(hi, ahead)
        if lo > hi:
            return (0.0, 0.0)  # no conflict: an empty merging zone
        return (max(lo, 0.0), min(hi, length))


def _local_limits(p: Path, entry: float, length: float
                  ) -> tuple[tuple[float, float, float], ...]:
    """The path's lower speed limits inside [entry, entry + length], zone-local."""
    laps = (-p.length, 0.0, p.length) if p.closed else (0.0,)
    out = []
    for a, b, lim in p.speed_limits():
        for lap in laps:
            lo, hi = max(a + lap - entry, 0.0), min(b + lap - entry, length)
            if hi - lo > SAME_POINT:
                out.append((lo, hi, lim))
    return tuple(sorted(out))


def _distance_along(p: Path, entry: float, q: Path) -> Callable[[float], float]:
    """Distance from the point at zone-local s on p to the nearest point of q."""

    def dist(s: float) -> float:
        pose = p.pose(entry + s)
        return q.project(pose.x, pose.y).distance

    return dist


def _s_on(c: Conflict, pid: str) -> float:
    """Zone-local s of conflict c on path pid (one of its two)."""
    return c.s_i if c.path_i == pid else c.s_j


def _walk(dist: Callable[[float], float], s: float, direction: float, length: float) -> float:
    """Zone-local s where, walking from s, the distance to the other path reaches CLEARANCE."""
    prev = s
    while abs(prev - s) < WALK_MAX:
        nxt = prev + direction * WALK_STEP
        if not 0.0 <= nxt <= length:
            return min(max(nxt, 0.0), length)
        if dist(nxt) >= CLEARANCE:
            a, b = prev, nxt
            for _ in range(4):  # to a millimetre
                mid = (a + b) / 2.0
                a, b = (mid, b) if dist(mid) < CLEARANCE else (a, mid)
            return b
        prev = nxt
    return prev


# ---- lint --------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class NearMiss:
    """Two paths pass within CLEARANCE of each other with no conflict point there."""

    a: str
    b: str
    s_a: float  # [m] where on a they come nearest
    s_b: float  # [m]
    distance: float  # [m]
    x: float  # [m]
    y: float  # [m]


def near_misses(paths: Mapping[str, Path], clearance: float = CLEARANCE,
                step: float = 0.01) -> list[NearMiss]:
    """Places where two paths come closer than `clearance` without a conflict point.

    A check for map authors, sampled every `step` metres (the conflict points themselves are
    exact): cars there would touch although no coordinator sees a conflict, which usually
    means two lanes are drawn too close or a join is off by a little.
    """
    import numpy as np
    from scipy.spatial import cKDTree

    def sample(p: Path) -> tuple[np.ndarray, np.ndarray]:
        s = np.linspace(0.0, p.length, max(int(p.length / step) + 1, 2))
        return s, np.array([p.pose(float(x))[:2] for x in s])

    samples = {pid: sample(p) for pid, p in paths.items()}
    trees = {pid: cKDTree(xy) for pid, (_, xy) in samples.items()}
    out: list[NearMiss] = []
    ids = list(paths)
    for i, pa in enumerate(ids):
        for pb in ids[i + 1:]:
            a, b = paths[pa], paths[pb]
            sa, xya = samples[pa]
            dist, idx = trees[pb].query(xya, distance_upper_bound=clearance)
            close = np.flatnonzero(np.isfinite(dist))
            if close.size == 0:
                continue
            rel = relate(a, b)
            marks = [m.s_a for m in rel.meetings]
            laps = (-a.length, 0.0) if a.closed else (0.0,)  # a stretch across a's origin
            stretches = [(sh.s_a + lap, sh.s_a + sh.length + lap) for sh in rel.shared
                         for lap in laps]
            runs = np.split(close, np.flatnonzero(np.diff(close) > 1) + 1)
            for run in runs:
                lo, hi = sa[run[0]] - step, sa[run[-1]] + step
                if any(lo <= m <= hi for m in marks) or any(
                        s0 <= hi and lo <= s1 for s0, s1 in stretches):
                    continue
                k = run[int(np.argmin(dist[run]))]
                out.append(NearMiss(pa, pb, float(sa[k]), float(samples[pb][0][idx[k]]),
                                    float(dist[k]), float(xya[k][0]), float(xya[k][1])))
    return out


@dataclass(frozen=True, slots=True)
class Unzoned:
    """A crossing or merge of two paths that no control zone covers for both of them."""

    kind: ConflictKind
    a: str
    s_a: float  # [m]
    b: str
    s_b: float  # [m]
    x: float  # [m]
    y: float  # [m]


def _covered(zones: Mapping[str, Zone], a: Path, s_a: float, b: Path, s_b: float) -> bool:
    def inside(p: Path, zp: ZonePath, s: float) -> bool:
        local = p.delta(zp.entry_s, s) if p.closed else s - zp.entry_s
        if p.closed and local < 0.0:
            local += p.length
        return -EPS <= local <= zp.length + EPS

    for z in zones.values():
        za, zb = z.paths.get(a.id), z.paths.get(b.id)
        if za is not None and zb is not None and inside(a, za, s_a) and inside(b, zb, s_b):
            return True
    return False


def unzoned(paths: Mapping[str, Path], zones: Mapping[str, Zone],
            among: set[str] | None = None) -> list[Unzoned]:
    """Crossings and merges outside every control zone, between paths in `among` (all).

    No coordinator or baseline sees them, so cars there can collide: a scenario refuses to
    put vehicles on such paths, and `minicity map check` lists them.
    """
    ids = [pid for pid in paths if among is None or pid in among]
    out: list[Unzoned] = []
    for i, pa in enumerate(ids):
        for pb in ids[i + 1:]:
            a, b = paths[pa], paths[pb]
            for ev in events(relate(a, b), a, b):
                if ev.kind == "diverge" or _covered(zones, a, ev.s_a, b, ev.s_b):
                    continue
                out.append(Unzoned(ev.kind, pa, ev.s_a, pb, ev.s_b, ev.x, ev.y))
    return out
