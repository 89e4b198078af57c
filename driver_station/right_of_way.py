"""Who goes first at a conflict point, as the scripted person at a driver station decides it.

A driver watches the crossings and merges ahead on their path (the map's control zones) and
the cars coming to them on the other path. A car already in the point is always waited for.
Among the cars coming, the driver gives way to the other human-driven ones (`among`): on a
path with a yield or stop sign to one on a priority path unless it is at least `gap_s` behind
them at the point (gap acceptance: a minor-road driver's critical gap), anywhere else to the
first to arrive (ties: the lower car id) — but not to one standing short of the point: it
waits, for the driver perhaps, or behind a car that does (two drivers standing at a crossing
both pull away, and the rules above pick one once both move). The CAVs are not given way to:
the coordinators plan them around the human cars' possible occupancy (mainframe/
occupancy.py) — the humans have priority — and a driver who waited for them would break
those plans. Giving way means stopping short of the point — of where the paths come within a
car's width, at a shallow merge — unless that is too late at the driver's comfortable
braking: then they go on. Arrival times are distance over speed, a crawl at least. Pure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

from mainframe.roadmap import Path, RoadMap
from vehicle_agent.car import LAB_CAR

HOLD_BACK_M = 0.2  # [m] a driver giving way stops their front this far short of the point
LOOK_M = 2.5  # [m] points this far ahead are watched, and cars this far before theirs
CRAWL = 0.1  # [m/s] arrival times are taken at least at this speed
STANDING = 0.02  # [m/s] a car this slow short of the point is waiting there, not coming
BRAKE = 0.45  # [m/s²] the driver's comfortable braking (IDM's b): stoppable or committed
LANE_HALF_WIDTH = 0.1  # [m] a car whose centre is this near the other path is on it
FRONT = LAB_CAR.length - LAB_CAR.rear_overhang  # [m] rear axle → front bumper
CENTRE = LAB_CAR.centre_offset()  # [m] rear axle → body centre


@dataclass(frozen=True, slots=True)
class Point:
    """A conflict point ahead on the driver's path (path s: unwrapped as the path's own)."""

    s: float  # [m] on the driver's path
    hold: float  # [m] where the driver's front stops to give way
    other: Path
    s_other: float  # [m] the point on the other path
    minor: bool  # the driver has a sign and the other path priority


def points(road: RoadMap, path_id: str) -> list[Point]:
    """Every crossing and merge of `path_id` in the map's zones."""
    out = []
    for zone in road.zones.values():
        zp = zone.paths.get(path_id)
        if zp is None:
            continue
        for c in zone.conflicts_of(path_id):
            if c.kind == "diverge":
                continue
            near = c.s_i if c.near_i is None else min(c.near_i, c.s_i)
            other = zone.paths[c.path_j]
            out.append(Point(zp.entry_s + c.s_i, zp.entry_s + max(near - HOLD_BACK_M, 0.0),
                             road.paths[c.path_j], other.entry_s + c.s_j,
                             zp.sign in ("yield", "stop") and other.priority))
    return out


class Car(Protocol):
    """Another car as the driver sees it: rear-axle pose and speed (human.Seen)."""

    @property
    def id(self) -> str: ...
    @property
    def x(self) -> float: ...
    @property
    def y(self) -> float: ...
    @property
    def yaw(self) -> float: ...
    @property
    def v(self) -> float: ...


class RightOfWay:
    """The give-way decisions of one driver on one path."""

    def __init__(self, road: RoadMap, path_id: str, gap_s: float,
                 among: frozenset[str] = frozenset()) -> None:
        self.path = road.paths[path_id]
        self.points = points(road, path_id)
        self.gap_s = gap_s
        self.among = among  # the other human-driven cars' ids

    def hold(self, me: str, s_front: float, v: float, others: list[Car]) -> float | None:
        """[m] how far ahead the driver must stop now to give way (None: nothing to give way
        to); `s_front` is the driver's front bumper on its path."""
        path = self.path
        best: float | None = None
        for p in self.points:
            d = path.delta(s_front, p.s)
            d_hold = path.delta(s_front, p.hold)
            if not 0.0 < d <= LOOK_M or d_hold < v * v / (2.0 * BRAKE):
                continue  # behind, far, or too late to stop short of it: it goes on
            t_me = d / max(v, CRAWL)
            if any(self._first(me, t_me, p, o) for o in others):
                best = d_hold if best is None else min(best, d_hold)
        return None if best is None else max(best, 0.0)

    def _first(self, me: str, t_me: float, p: Point, o: Car) -> bool:
        """Whether `o` goes before the driver at `p`."""
        cx, cy = o.x + CENTRE * math.cos(o.yaw), o.y + CENTRE * math.sin(o.yaw)
        pr = p.other.project(cx, cy, o.yaw, hint=p.s_other, window=(LOOK_M, LAB_CAR.length))
        if pr.distance > LANE_HALF_WIDTH or abs(pr.heading_error) > 0.8:
            return False  # not on the other path near the point
        d_o = p.other.delta(pr.s - CENTRE + FRONT, p.s_other)  # its front to the point
        if d_o <= 0.0:
            return -d_o < LAB_CAR.length + 0.07  # in the point now (its rear not yet past)
        if o.id not in self.among:
            return False  # a CAV: it keeps clear of the driver
        if o.v < STANDING:
            return False  # standing short of the point: waiting (for the driver, perhaps)
        t_o = d_o / max(o.v, CRAWL)
        if p.minor:
            return t_o < t_me + self.gap_s
        return t_o < t_me or (t_o == t_me and o.id < me)

