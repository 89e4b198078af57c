"""The road map: a database of line and arc segments joined into paths.

A segment is a start pose (x, y, heading), a length and a curvature (0 for a line, ±1/R for
an arc, counter-clockwise positive). A path is an ordered list of segments, continuous in
position and heading; a closed path ends where it starts, and its arc length s wraps.

Map matching (`Path.project`) runs per pose at 100 Hz for every car, so it is plain-float
Python (no numpy on scalars) and, given the previous s as a hint, only looks at the segments
inside a short window around it: a car never jumps to another lap of a path that passes the
same place twice. Pure: no I/O.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import NamedTuple

from mainframe.zone import Zone

TWO_PI = 2.0 * math.pi
JOINT_TOL = 1e-3  # [m] and [rad]: largest gap allowed between consecutive segments
HEADING_FREE = math.pi / 4  # [rad] heading errors up to this do not sway a match ...
HEADING_WEIGHT = 0.1  # [m/rad] ... beyond it each radian counts like this much distance
DEFAULT_WINDOW = (0.5, 1.0)  # [m] how far behind / ahead of the hint a projection looks


def wrap_angle(a: float) -> float:
    """Angle in [-π, π]."""
    return math.remainder(a, TWO_PI)


def match_cost(distance: float, heading_error: float) -> float:
    """How badly a candidate point fits a pose [m].

    Heading decides only between candidates pointing very differently (a self-crossing, a
    lane driven the other way); near a joint of two segments, whose headings differ little,
    distance alone decides, so a car with a few degrees of heading error is matched exactly.
    """
    return distance + HEADING_WEIGHT * max(0.0, abs(heading_error) - HEADING_FREE)


class Pose(NamedTuple):
    x: float  # [m]
    y: float  # [m]
    heading: float  # [rad], counter-clockwise from +x


class Projection(NamedTuple):
    """A point matched to a path."""

    s: float  # [m] arc length of the nearest point (outside [0, L] only past an open end)
    offset: float  # [m] signed lateral offset, positive to the left of the path
    heading_error: float  # [rad] pose heading − path heading (0 when no heading was given)
    distance: float  # [m] distance to the matched point (|offset| unless clamped to a window)
    heading: float  # [rad] path heading at s


@dataclass(frozen=True, slots=True)
class Segment:
    """A line (curvature 0) or an arc of constant curvature, from a start pose."""

    id: str
    x: float  # [m] start
    y: float  # [m]
    heading: float  # [rad] at the start
    length: float  # [m]
    curvature: float = 0.0  # [1/m] +1/R turns left (counter-clockwise), -1/R right
    speed_limit: float | None = None  # [m/s] a lower limit here (None: the scenario's vmax)
    # derived once: unit tangent at the start; for arcs centre, radius, turn sign, start angle
    cos0: float = field(init=False, repr=False, compare=False)
    sin0: float = field(init=False, repr=False, compare=False)
    cx: float = field(init=False, repr=False, compare=False)
    cy: float = field(init=False, repr=False, compare=False)
    radius: float = field(init=False, repr=False, compare=False)  # [m] inf for a line
    turn: float = field(init=False, repr=False, compare=False)  # +1 left, -1 right, 0 line
    phi0: float = field(init=False, repr=False, compare=False)  # [rad] start angle at centre

    def __post_init__(self) -> None:
        if not self.length > 0.0:
            raise ValueError(f"segment {self.id}: length must be positive, got {self.length}")
        put = object.__setattr__
        c, s = math.cos(self.heading), math.sin(self.heading)
        put(self, "cos0", c)
        put(self, "sin0", s)
        if self.curvature == 0.0:
            put(self, "cx", math.nan)
            put(self, "cy", math.nan)
            put(self, "radius", math.inf)
            put(self, "turn", 0.0)
            put(self, "phi0", math.nan)
        else:
            r = 1.0 / abs(self.curvature)
            turn = math.copysign(1.0, self.curvature)
            put(self, "radius", r)
            put(self, "turn", turn)
            put(self, "cx", self.x - turn * r * s)
            put(self, "cy", self.y + turn * r * c)
            put(self, "phi0", self.heading - turn * math.pi / 2.0)

    @property
    def is_arc(self) -> bool:
        return self.curvature != 0.0

    @property
    def sweep(self) -> float:
        """[rad] signed change of heading along the segment."""
        return self.curvature * self.length

    def pose_at(self, t: float) -> Pose:
        """Pose at local arc length t (extrapolates the line or circle outside [0, length])."""
        if self.curvature == 0.0:
            return Pose(self.x + t * self.cos0, self.y + t * self.sin0, self.heading)
        phi = self.phi0 + self.curvature * t
        r = self.radius
        return Pose(self.cx + r * math.cos(phi), self.cy + r * math.sin(phi),
                    self.heading + self.curvature * t)

    @property
    def end(self) -> Pose:
        return self.pose_at(self.length)

    def project(self, px: float, py: float, lo: float, hi: float) -> tuple[float, float, float]:
        """Nearest point to (px, py) with local s in [lo, hi]: (t, signed offset, distance)."""
        if self.curvature == 0.0:
            dx, dy = px - self.x, py - self.y
            t = dx * self.cos0 + dy * self.sin0
            lat = dy * self.cos0 - dx * self.sin0
            if lo <= t <= hi:
                return t, lat, abs(lat)
            tc = lo if t < lo else hi
            return tc, lat, math.hypot(t - tc, lat)
        rx, ry = px - self.cx, py - self.cy
        r = math.hypot(rx, ry)
        rad = self.radius
        ang = (self.turn * (math.atan2(ry, rx) - self.phi0)) % TWO_PI
        a, b = lo / rad, hi / rad
        if a <= ang <= b:
            return ang * rad, self.turn * (rad - r), abs(rad - r)
        # outside the allowed angular range: the nearer end by angle is the nearer point
        da = abs(math.remainder(ang - a, TWO_PI))
        db = abs(math.remainder(ang - b, TWO_PI))
        tc = lo if da <= db else hi
        q = self.pose_at(tc)
        ex, ey = px - q.x, py - q.y
        return tc, ey * math.cos(q.heading) - ex * math.sin(q.heading), math.hypot(ex, ey)


def lead_to(end: Pose, length: float, curvature: float) -> Pose:
    """Start pose from which `length` at constant `curvature` ends exactly at `end`."""
    back = Segment("", end.x, end.y, end.heading + math.pi, length, -curvature).end
    return Pose(back.x, back.y, wrap_angle(back.heading - math.pi))


def joint_gap(a: Pose, b: Pose) -> tuple[float, float]:
    """(position gap [m], heading gap [rad]) between two poses that should coincide."""
    return math.hypot(b.x - a.x, b.y - a.y), abs(wrap_angle(b.heading - a.heading))


@dataclass(frozen=True, slots=True, eq=False)
class Path:
    """Segments driven in order; s runs from 0 at the first segment's start."""

    id: str
    segments: tuple[Segment, ...]
    closed: bool = False
    starts: tuple[float, ...] = field(init=False, repr=False)  # [m] s at each segment start
    length: float = field(init=False)  # [m]

    def __post_init__(self) -> None:
        if not self.segments:
            raise ValueError(f"path {self.id}: no segments")
        pairs = list(zip(self.segments, self.segments[1:], strict=False))
        if self.closed:
            pairs.append((self.segments[-1], self.segments[0]))
        for a, b in pairs:
            dpos, dhead = joint_gap(a.end, b.pose_at(0.0))
            if dpos > JOINT_TOL or dhead > JOINT_TOL:
                raise ValueError(f"path {self.id}: {b.id} does not continue {a.id} "
                                 f"({dpos * 1e3:.1f} mm, {math.degrees(dhead):.2f}°)")
        starts, s = [], 0.0
        for seg in self.segments:
            starts.append(s)
            s += seg.length
        object.__setattr__(self, "starts", tuple(starts))
        object.__setattr__(self, "length", s)

    def speed_limits(self) -> tuple[tuple[float, float, float], ...]:
        """(s from, s to, limit [m/s]) of each stretch of consecutive segments with one lower
        limit, in path order."""
        out: list[tuple[float, float, float]] = []
        for seg, s0 in zip(self.segments, self.starts, strict=True):
            lim = seg.speed_limit
            if lim is None:
                continue
            if out and out[-1][1] == s0 and out[-1][2] == lim:
                out[-1] = (out[-1][0], s0 + seg.length, lim)
            else:
                out.append((s0, s0 + seg.length, lim))
        return tuple(out)

    def speed_limit_at(self, s: float) -> float:
        """[m/s] the lower limit at s (inf where the scenario's vmax holds)."""
        lim = self.segments[self.index(s)].speed_limit
        return math.inf if lim is None else lim

    def wrap(self, s: float) -> float:
        """s in [0, L) on a closed path; unchanged on an open one."""
        if not self.closed:
            return s
        s %= self.length
        return 0.0 if s >= self.length else s  # a tiny negative s rounds up to L

    def delta(self, s_from: float, s_to: float) -> float:
        """Signed arc length from s_from to s_to (the shorter way round on a closed path)."""
        d = s_to - s_from
        return math.remainder(d, self.length) if self.closed else d

    def index(self, s: float) -> int:
        """Index of the segment that holds s (clamped to the first / last segment)."""
        k = bisect_right(self.starts, self.wrap(s)) - 1
        return min(max(k, 0), len(self.segments) - 1)

    def pose(self, s: float) -> Pose:
        """Pose at arc length s (heading in [-π, π]); an open path extends along its end
        tangents."""
        s = self.wrap(s)
        if not self.closed and s > self.length:  # past an open path's end: its end tangent
            end = self.segments[-1].end
            d = s - self.length
            return Pose(end.x + d * math.cos(end.heading), end.y + d * math.sin(end.heading),
                        wrap_angle(end.heading))
        k = self.index(s)
        seg = self.segments[k]
        t = s - self.starts[k]
        if t < 0.0:  # before an open path's start: along the start tangent
            return Pose(seg.x + t * seg.cos0, seg.y + t * seg.sin0, wrap_angle(seg.heading))
        q = seg.pose_at(t)
        return Pose(q.x, q.y, wrap_angle(q.heading))

    def _window(self, hint: float | None, window: tuple[float, float]
                ) -> Iterator[tuple[Segment, float, float, float]]:
        """(segment, s at its start, local lo, local hi) for each segment the window touches."""
        n, total = len(self.segments), self.length
        if hint is None or (self.closed and window[0] + window[1] >= total):
            for seg, s0 in zip(self.segments, self.starts, strict=True):
                yield seg, s0, 0.0, seg.length
            return
        u0, u1 = hint - window[0], hint + window[1]
        if self.closed:
            base = math.floor(u0 / total) * total
            u0, u1 = u0 - base, u1 - base
        else:
            u0 = min(max(u0, 0.0), total)
            u1 = min(max(u1, u0), total)
        k = self.index(u0)
        lap = 0.0
        while True:
            seg = self.segments[k]
            s0 = self.starts[k] + lap
            if s0 > u1 or (s0 == u1 and s0 > u0):
                return
            lo, hi = max(u0 - s0, 0.0), min(u1 - s0, seg.length)
            if lo <= hi:
                yield seg, s0, lo, hi
            k += 1
            if k == n:
                if not self.closed:
                    return
                k, lap = 0, lap + total

    def stretch(self, s: float, length: float) -> tuple[tuple[Segment, float, float], ...]:
        """The pieces (segment, local lo, local hi) of the path from s on for `length`: what
        `distance_to` measures against."""
        return tuple((seg, lo, hi) for seg, _, lo, hi in self._window(s, (0.0, length)))

    @staticmethod
    def distance_to(x: float, y: float,
                    pieces: tuple[tuple[Segment, float, float], ...]) -> float:
        """[m] from (x, y) to the nearest point of a `stretch` (its ends not extended)."""
        return min(seg.project(x, y, lo, hi)[2] for seg, lo, hi in pieces)

    def project(self, x: float, y: float, heading: float | None = None, *,
                hint: float | None = None,
                window: tuple[float, float] = DEFAULT_WINDOW) -> Projection:
        """Match a pose to this path.

        With `hint` (the previous s), only s in [hint − window[0], hint + window[1]] is
        considered, so the result never jumps to a far part of the path that passes close by
        (another lap, an overlapping stretch); a pose outside the window is matched to the
        window's nearest point, and its large distance tells the caller. Without a hint the
        whole path is searched. `heading`, when given, tells apart candidates that point very
        differently (`match_cost`). Past an open path's ends the start and end tangents
        extend it (s < 0 or s > L).
        """
        best_cost = math.inf
        best: tuple[Segment, float, float, float, float] | None = None
        for seg, s0, lo, hi in self._window(hint, window):
            t, lat, dist = seg.project(x, y, lo, hi)
            cost = dist
            if heading is not None:
                cost = match_cost(dist, wrap_angle(heading - seg.heading - seg.curvature * t))
            if cost < best_cost:
                best_cost, best = cost, (seg, s0, t, lat, dist)
        assert best is not None  # the window always touches at least one segment
        seg, s0, t, lat, dist = best
        s = s0 + t
        path_heading = seg.heading + seg.curvature * t
        if not self.closed and (s <= 0.0 or s >= self.length):
            end = self.pose(0.0 if s <= 0.0 else self.length)
            c, sn = math.cos(end.heading), math.sin(end.heading)
            along = (x - end.x) * c + (y - end.y) * sn
            if (s <= 0.0 and along < 0.0) or (s >= self.length and along > 0.0):
                lat = (y - end.y) * c - (x - end.x) * sn
                s, dist, path_heading = s + along, abs(lat), end.heading
        s = self.wrap(s)
        herr = 0.0 if heading is None else wrap_angle(heading - path_heading)
        return Projection(s, lat, herr, dist, wrap_angle(path_heading))


@dataclass(frozen=True, slots=True, eq=False)
class RoadMap:
    """Segments, the paths made of them and the control zones computed from them."""

    name: str
    segments: Mapping[str, Segment]
    paths: Mapping[str, Path]
    zones: Mapping[str, Zone] = field(default_factory=dict)
    source: str = "<memory>"  # the file it was read from, for messages

    def match(self, x: float, y: float, heading: float | None = None, *,
              path: str | None = None, hint: float | None = None) -> tuple[str, Projection]:
        """Best (path id, projection) for a pose; with `path` given, only that path.

        A car that knows its path should pass it (and its previous s as `hint`): on
        overlapping paths a pose is equally near both, and only the hint keeps it on its own.
        """
        if path is not None:
            return path, self.paths[path].project(x, y, heading, hint=hint)
        found: tuple[str, Projection] | None = None
        best = math.inf
        for pid, p in self.paths.items():
            pr = p.project(x, y, heading)
            cost = match_cost(pr.distance, pr.heading_error)
            if cost < best:
                best, found = cost, (pid, pr)
        if found is None:
            raise ValueError(f"map {self.name} has no paths")
        return found
