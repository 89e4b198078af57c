"""Automatic emergency braking: the car's own last line of defence, independent of the
mainframe and of the V2I link. Pure.

From the mocap scene (every body at 20 Hz) the agent finds the nearest body in its lane ahead
— within `half_width` of its path, whatever its heading, so a car crossing in front counts —
and brakes when that gap is less than it needs to stop at `decel` plus `margin`. Plans keep
cars much further apart; this fires when a plan's assumption broke (a car stopped by a lost
link, a hung process, a failed agent) and the reference that would have stopped this car in
time has not arrived.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from mainframe.roadmap import Path
from schemas.vehicle import BodyState
from vehicle_agent.bodies import body_gap, corners
from vehicle_agent.car import LAB_CAR

NS = 1_000_000_000
HALF_DIAGONAL = math.hypot(LAB_CAR.length / 2, LAB_CAR.width / 2)  # [m] centre to a corner
CENTRE = LAB_CAR.centre_offset()  # [m] rear axle to the footprint's centre


@dataclass(frozen=True, slots=True)
class AebParams:
    decel: float = 0.6  # [m/s²] what braking on the brake current surely achieves
    margin: float = 0.04  # [m] body gap kept at standstill
    half_width: float = LAB_CAR.width  # [m] a body's centre this close to the path is in the lane
    look_ahead: float = 1.0  # [m]
    max_age_s: float = 0.5  # [s] an older scene says nothing


def reach(v: float, p: AebParams = AebParams()) -> float:
    """[m] the largest body gap at which `must_brake` can hold for a car at speed v."""
    return v * v / (2.0 * p.decel) + p.margin


def obstacle_ahead(path: Path, s: float, me: BodyState, bodies: list[BodyState], now_ns: int,
                   p: AebParams = AebParams(), within: float = math.inf) -> tuple[float, float]:
    """(body gap [m], its speed along the path [m/s]) of the nearest other body in the lane
    ahead of `me` (at path s); (inf, 0) if none. A stale position is conservative for a car
    ahead that moves on; a body crossing the lane has no speed along it.

    `within` [m]: only a body whose gap may be less counts (the brake asks for `reach(v)`:
    most of a city's bodies are then too far to project onto the lane at all)."""
    best, best_v = math.inf, 0.0
    # the gap is at least the rear axles' distance less a footprint's reach on either side
    reach2 = min(p.look_ahead + LAB_CAR.length, within + 2.0 * (HALF_DIAGONAL + abs(CENTRE))) ** 2
    oldest = now_ns - p.max_age_s * NS
    mx, my = me.x, me.y
    # the lane ahead, measured once; past an open path's ends `project` extends it instead
    pieces = path.stretch(s, p.look_ahead) if path.closed or (
        0.0 <= s and s + p.look_ahead < path.length) else None
    near: list[tuple[float, BodyState, float]] = []  # (centre distance, body, its s)
    cx, cy = _centre(me)
    for b in bodies:
        dx, dy = b.x - mx, b.y - my
        if dx * dx + dy * dy > reach2 or b.body == me.body or b.capture_ns < oldest:
            continue
        if pieces is not None and path.distance_to(b.x, b.y, pieces) > p.half_width:
            continue  # out of the lane (what the projection would say, at a third the cost)
        pr = path.project(b.x, b.y, None, hint=s, window=(0.0, p.look_ahead))
        if pr.distance > p.half_width or path.delta(s, pr.s) <= 0.0:
            continue  # out of the lane, or beside or behind the rear axle: not ahead
        bx, by = _centre(b)
        near.append((math.hypot(bx - cx, by - cy), b, pr.s))
    if not near:
        return best, best_v
    mine = corners(mx, my, me.yaw)
    for d, b, sb in sorted(near, key=lambda n: n[0]):
        if d - 2.0 * HALF_DIAGONAL >= best:
            break  # this body and every further one cannot be nearer than the best
        gap = body_gap(mine, corners(b.x, b.y, b.yaw))
        if gap < best:
            best = gap
            best_v = max(0.0, b.v * math.cos(b.yaw - path.pose(sb).heading))
    return best, best_v


def _centre(b: BodyState) -> tuple[float, float]:
    """A body's footprint centre (its footprint lies within HALF_DIAGONAL of it)."""
    return b.x + CENTRE * math.cos(b.yaw), b.y + CENTRE * math.sin(b.yaw)


def must_brake(v: float, gap: float, v_other: float = 0.0, p: AebParams = AebParams()) -> bool:
    """Whether a car at speed v, braking at `decel`, can no longer stay behind a body `gap`
    ahead that goes on at `v_other` along the lane (the worst case: it stops no faster)."""
    closing = max(0.0, v * v - v_other * v_other) / (2.0 * p.decel)
    return gap < closing + p.margin
