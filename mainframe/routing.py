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

Objective = Literal["length", "time"]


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


def cost(seg: Segment, objective: Objective, vmax: float) -> float:
    """A segment's cost: [m], or [s] at free flow (vmax, or its lower limit)."""
    if objective == "length":
        return seg.length
    return seg.length / min(vmax, seg.speed_limit or math.inf)


@dataclass(frozen=True, slots=True)
class Route:
    segments: tuple[str, ...]
    length: float  # [m]
    free_time_s: float  # [s] at free flow


def route(road: RoadMap, source: str, target: str, objective: Objective = "time",
          vmax: float = 0.5) -> Route | None:
    """The cheapest route from segment `source` (its start) to segment `target` (its end),
    or None if there is none. Raises KeyError for an unknown segment."""
    segs = road.segments
    for sid in (source, target):
        if sid not in segs:
            raise KeyError(sid)
    nxt = successors(segs)
    best = {source: cost(segs[source], objective, vmax)}
    back: dict[str, str] = {}
    heap = [(best[source], source)]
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
                         sum(cost(segs[i], "time", vmax) for i in ids))
        for b in nxt[sid]:
            cb = c + cost(segs[b], objective, vmax)
            if cb < best.get(b, math.inf):
                best[b], back[b] = cb, sid
                heapq.heappush(heap, (cb, b))
    return None


def as_path(road: RoadMap, r: Route, pid: str) -> Path:
    """A route as a path of the map (its joints checked like a declared path's)."""
    return Path(pid, tuple(road.segments[s] for s in r.segments))
