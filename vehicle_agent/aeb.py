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
from vehicle_agent.car import LAB_CAR

NS = 1_000_000_000


@dataclass(frozen=True, slots=True)
class AebParams:
    decel: float = 0.6  # [m/s²] what braking on the brake current surely achieves
    margin: float = 0.04  # [m] body gap kept at standstill
    half_width: float = LAB_CAR.width  # [m] a body's centre this close to the path is in the lane
    look_ahead: float = 1.0  # [m]
    max_age_s: float = 0.5  # [s] an older scene says nothing


def gap_ahead(path: Path, s: float, bodies: list[BodyState], me: str, now_ns: int,
              p: AebParams = AebParams()) -> float:
    """[m] body gap to the nearest other body in the lane ahead (inf: none), each carried
    forward by nothing: a stale position is conservative for a car ahead that is moving."""
    me_pose = path.pose(s)
    best = math.inf
    front = LAB_CAR.length - LAB_CAR.rear_overhang
    for b in bodies:
        if b.body == me or (now_ns - b.capture_ns) / NS > p.max_age_s:
            continue
        if math.hypot(b.x - me_pose.x, b.y - me_pose.y) > p.look_ahead + LAB_CAR.length:
            continue
        pr = path.project(b.x, b.y, None, hint=s, window=(0.0, p.look_ahead))
        if pr.distance > p.half_width:
            continue
        along = path.delta(s, pr.s)
        if along <= 0.0:
            continue  # beside or behind the rear axle: not ahead
        # its nearest point: the rear bumper of a car ahead, the near side of one crossing
        gap = along - front - max(LAB_CAR.rear_overhang, LAB_CAR.width / 2)
        best = min(best, max(0.0, gap))
    return best


def must_brake(v: float, gap: float, p: AebParams = AebParams()) -> bool:
    """Whether a car at speed v can no longer stop short of a body `gap` ahead."""
    return gap < v * v / (2.0 * p.decel) + p.margin
