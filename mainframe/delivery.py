"""Air–ground delivery: where and when a drone meets a car, from the car's planned trajectory.

Inside a control zone the coordinator's plan says where the car will be at every instant, so
the mainframe can pick a meeting point on it ahead of time: the latest moment of the plan that
leaves the car `margin_s` before its zone exit, and no earlier than the drone can be there
first (take-off, flight at its cruise speed, `slack_s` to spare). Pure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from mainframe.cav import NS, Ref
from mainframe.roadmap import Path
from vehicle_agent.car import LAB_CAR


@dataclass(frozen=True, slots=True)
class DroneModel:
    cruise_speed: float = 0.6  # [m/s] horizontal, what the drone holds between points
    takeoff_s: float = 3.0  # [s] to climb to cruise height
    slack_s: float = 3.0  # [s] the drone hovers at the point at least this long before
    margin_s: float = 1.0  # [s] before the car's plan ends


@dataclass(frozen=True, slots=True)
class Rendezvous:
    t_ns: int
    x: float  # [m] the car's body centre then
    y: float


def car_position(plan: Ref, path: Path, t_ns: int) -> tuple[float, float]:
    """Where the centre of the car's body is at t_ns on its planned trajectory."""
    tau = (min(max(t_ns, plan.t0_ns), plan.tf_ns) - plan.t0_ns) / NS
    s = plan.s0 + ((plan.a * tau + plan.b) * tau + plan.c) * tau + plan.d
    pose = path.pose(s + LAB_CAR.centre_offset())
    return pose.x, pose.y


def rendezvous(plan: Ref, path: Path, drone_xy: tuple[float, float], now_ns: int,
               model: DroneModel = DroneModel()) -> Rendezvous | None:
    """The meeting point on `plan` (a zone trajectory), or None if the drone cannot be first."""
    latest = plan.tf_ns - int(model.margin_s * NS)
    x, y = car_position(plan, path, latest)
    flight = model.takeoff_s + math.hypot(x - drone_xy[0], y - drone_xy[1]) / model.cruise_speed
    if now_ns + int((flight + model.slack_s) * NS) > latest:
        return None
    return Rendezvous(latest, x, y)
