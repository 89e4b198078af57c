"""The road graph of a map and routes through it. Pure.

Connectivity is geometry: segment b may follow segment a where a ends exactly where b starts
(position and heading within the joints' tolerance, the test a path's joints pass), so a map
says which segment follows which by placing them — a junction is a segment end where several
start. A route is a shortest path over that graph by Dijkstra, its cost a segment's length
or its free-flow time (at vmax, or at the segment's lower limit); a route is a path like a
declared one (`as_path`).
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Literal

from mainframe.roadmap import JOINT_TOL, Path, RoadMap, Segment, joint_gap

Objective = Literal["length", "time", "energy"]


def successors(segments: Mapping[str, Segment]) -> dict[str, list[str]]:
    """For each segment, the segments that may follow it, by id."""
    starts: dict[tuple[int, int], list[Segment]] = {}
    cell = 10.0 * JOINT_TOL  # a start is looked for in its grid cell and the neighbours
    for seg in segments.values():
        starts.setdefault((round(seg.x / cell), round(seg.y / cell)), []).append(seg)
    out: dict[str, list[str]] = {}
    for sid, seg in segments.items():
        end = seg.end
        cx, cy = round(end.x / cell), round(end.y / cell)
        nxt = [b.id for dx in (-1, 0, 1) for dy in (-1, 0, 1)
               for b in starts.get((cx + dx, cy + dy), ())
               if max(joint_gap(end, b.pose_at(0.0))) <= JOINT_TOL]  # itself: a loop
        out[sid] = sorted(nxt)
    return out


def dead_ends(road: RoadMap) -> list[str]:
    """Segments nothing may follow that end no path: a lane that leads nowhere."""
    nxt = successors(road.segments)
    ends = {p.segments[-1].id for p in road.paths.values() if not p.closed}
    return sorted(sid for sid, after in nxt.items() if not after and sid not in ends)


def cost(seg: Segment, objective: Literal["length", "time"], vmax: float) -> float:
    """A segment's own cost: [m], or [s] at free flow (vmax, or its lower limit)."""
    if objective == "length":
        return seg.length
    return seg.length / free_speed(seg, vmax)


def free_speed(seg: Segment, vmax: float) -> float:
    """[m/s] vmax, or the segment's lower limit."""
    return min(vmax, seg.speed_limit or math.inf)


def zone_segments(road: RoadMap) -> dict[str, dict[str, float]]:
    """For each segment, the control zones any of its length lies in (on any zone path),
    each with the shortest of those zone paths' lengths: the stretch a delay is absorbed on."""
    out: dict[str, dict[str, float]] = {sid: {} for sid in road.segments}
    for zid, zone in road.zones.items():
        for pid, zp in zone.paths.items():
            path = road.paths[pid]
            a, b = zp.entry_s, zp.entry_s + zp.length
            for seg, s0 in zip(path.segments, path.starts, strict=True):
                for lap in ((-path.length, 0.0, path.length) if path.closed else (0.0,)):
                    if s0 + lap < b - JOINT_TOL and s0 + lap + seg.length > a + JOINT_TOL:
                        here = out[seg.id]
                        here[zid] = min(here.get(zid, math.inf), zp.length)
    return out


@dataclass(frozen=True, slots=True)
class Prediction:
    time_s: float  # [s] free flow, speed changes and zone delays
    energy: float  # [m²/s³] ½∫u² dt
    zones: tuple[str, ...]  # the zones entered, in order


def _change(a: Segment, b: Segment, vmax: float) -> tuple[float, float]:
    """(extra time [s], energy) of the speed change from segment a onto b."""
    va, vb = free_speed(a, vmax), free_speed(b, vmax)
    if va == vb:
        return 0.0, 0.0
    on = a if vb < va else b  # slow down before the slower one, speed up on the faster one
    length, v = on.length, free_speed(on, vmax)
    return (2.0 * length / (va + vb) - length / v,
            (vb - va) ** 2 * (va + vb) / (4.0 * length))


def _wait(delay: float, v: float, stretch: float) -> float:
    """Energy of arriving `delay` late over `stretch` at speed v, and leaving at v."""
    if delay <= 0.0 or stretch <= 0.0:
        return 0.0
    t = stretch / v + delay
    return 6.0 * v * v * delay * delay / t ** 3


def _onto(road: RoadMap, prev: str | None, sid: str, vmax: float, delays: Mapping[str, float],
          zones_of: Mapping[str, Mapping[str, float]]) -> tuple[float, float, list[str]]:
    """(time [s], energy, zones entered) that driving onto segment `sid` after `prev` adds:
    a function of the pair alone, so Dijkstra over segments is exact."""
    seg = road.segments[sid]
    t, e = seg.length / free_speed(seg, vmax), 0.0
    if prev is not None:
        dt, e = _change(road.segments[prev], seg, vmax)
        t += dt
    before = zones_of[prev] if prev is not None else {}
    entered = sorted(z for z in zones_of[sid] if z not in before)
    for zid in entered:
        d = delays.get(zid, 0.0)
        t += d
        e += _wait(d, free_speed(seg, vmax), zones_of[sid][zid])
    return t, e, entered


def predict(road: RoadMap, segs: tuple[str, ...], vmax: float = 0.5,
            delays: Mapping[str, float] | None = None,
            zones_of: Mapping[str, Mapping[str, float]] | None = None) -> Prediction:
    """What driving `segs` in turn is predicted to take (see the module's docstring)."""
    delays = delays or {}
    zones_of = zone_segments(road) if zones_of is None else zones_of
    time_s = energy = 0.0
    entered: list[str] = []
    for k, sid in enumerate(segs):
        t, e, zs = _onto(road, segs[k - 1] if k else None, sid, vmax, delays, zones_of)
        time_s, energy = time_s + t, energy + e
        entered += zs
    return Prediction(time_s, energy, tuple(entered))


@dataclass(frozen=True, slots=True)
class Route:
    segments: tuple[str, ...]
    length: float  # [m]
    free_time_s: float  # [s] at free flow
    predicted: Prediction


def route(road: RoadMap, source: str, target: str, objective: Objective = "time",
          vmax: float = 0.5, delays: Mapping[str, float] | None = None) -> Route | None:
    """The cheapest route from segment `source` (its start) to segment `target` (its end),
    or None if there is none: by length, by predicted time, or by predicted energy (time
    breaking ties). Raises KeyError for an unknown segment."""
    segs = road.segments
    for sid in (source, target):
        if sid not in segs:
            raise KeyError(sid)
    delays = delays or {}
    zones_of = zone_segments(road)
    nxt = successors(segs)

    def enter(prev: str | None, sid: str) -> tuple[float, float, float]:
        t, e, _ = _onto(road, prev, sid, vmax, delays, zones_of)
        return segs[sid].length, t, e

    def key(c: tuple[float, float, float]) -> tuple[float, float]:
        length, t, e = c
        return (length, t) if objective == "length" else (t, e) if objective == "time" \
            else (e, t)

    start = enter(None, source)
    best: dict[str, tuple[float, float]] = {source: key(start)}
    back: dict[str, str] = {}
    heap = [(key(start), source)]
    while heap:
        c, sid = heapq.heappop(heap)
        if c > best[sid]:
            continue
        if sid == target:
            chain = [sid]
            while chain[-1] in back:
                chain.append(back[chain[-1]])
            ids = tuple(reversed(chain))
            return Route(ids, sum(segs[i].length for i in ids),
                         sum(cost(segs[i], "time", vmax) for i in ids),
                         predict(road, ids, vmax, delays, zones_of))
        for b in nxt[sid]:
            add = key(enter(sid, b))
            cb = (c[0] + add[0], c[1] + add[1])
            if cb < best.get(b, (math.inf, math.inf)):
                best[b], back[b] = cb, sid
                heapq.heappush(heap, (cb, b))
    return None


def as_path(road: RoadMap, r: Route, pid: str) -> Path:
    """A route as a path of the map (its joints checked like a declared path's)."""
    return Path(pid, tuple(road.segments[s] for s in r.segments))
