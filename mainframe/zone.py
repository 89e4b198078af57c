"""A control zone as the planner and the coordinators see it: paths, lengths, conflict points.

This is the seam between the road map (which computes it from geometry) and the coordination
logic (which only needs zone-local arc lengths). Every `s` here is measured along one path from
that path's control-zone entry, in metres.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

ConflictKind = Literal["cross", "merge", "diverge"]
ZoneKind = Literal["roundabout", "intersection", "junction", "merge", "lane_drop", "lane_change",
                   "passing", "speed_reduction", "other"]
Sign = Literal["none", "yield", "stop"]


@dataclass(frozen=True, slots=True)
class ZonePath:
    """One path's stretch through a control zone."""

    path: str  # path id in the map
    entry_s: float  # [m] arc length along the whole path where the control zone starts
    length: float  # [m] S: zone entry to zone exit along this path
    merging_zone: tuple[float, float]  # [m] zone-local [start, end] of the merging zone
    sign: Sign = "none"  # baseline control at this path's line (yield sign or four-way stop)
    stop_line: float | None = None  # [m] zone-local s of the yield/stop line, if sign != none
    priority: bool = False  # has right of way over yielding paths (yield baseline)
    speed_limits: tuple[tuple[float, float, float], ...] = ()  # zone-local (sa, sb, limit)


@dataclass(frozen=True, slots=True)
class Conflict:
    """A conflict point between two paths of one zone, computed from the map's geometry.

    cross: the paths intersect at one point. merge: they join at this point and share the rest
    of the zone. diverge: they share the zone up to this point and then separate. Where two
    paths meet at a shallow angle, cars on them may touch well before the point: `near_i` is
    where path_i first comes within CLEARANCE of path_j (a car waiting for the other path
    keeps its front short of it).
    """

    node: str  # label, e.g. "n1"
    kind: ConflictKind
    path_i: str
    s_i: float  # [m] zone-local s on path_i
    path_j: str
    s_j: float  # [m] zone-local s on path_j
    x: float = 0.0  # [m] world position, for plots
    y: float = 0.0
    near_i: float | None = None  # [m] zone-local s on path_i; None: s_i (a diverge)
    near_j: float | None = None  # [m] the same on path_j
    clear_i: float | None = None  # [m] a diverge: where path_i is first CLEARANCE away from
    clear_j: float | None = None  # path_j after the point (cars side by side touch before)


@dataclass(frozen=True, slots=True)
class Zone:
    """A control zone: its paths and the conflict points among them."""

    id: str
    paths: dict[str, ZonePath]
    conflicts: tuple[Conflict, ...] = field(default=())
    kind: ZoneKind = "other"  # what bottleneck it is, for the results' per-zone figures

    def conflicts_of(self, path: str) -> list[Conflict]:
        """Conflicts involving `path`, oriented so that `path_i == path`."""
        out: list[Conflict] = []
        for c in self.conflicts:
            if c.path_i == path:
                out.append(c)
            elif c.path_j == path:
                out.append(Conflict(c.node, c.kind, c.path_j, c.s_j, c.path_i, c.s_i, c.x, c.y,
                                    c.near_j, c.near_i, c.clear_j, c.clear_i))
        return out
