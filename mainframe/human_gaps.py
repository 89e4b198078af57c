"""How close the CAVs came to the human-driven cars, and whose doing it was.

A human car behind a CAV in its own lane keeps its own distance (its driver, or the scripted
one, chose it); any other closeness between the two — a CAV crossing in front of it, merging
in, closing on it from behind — is the CAV's move. Each pair is compared at every instant of
the truth grid (`results.on_grid`): the body gap goes to `following` when the CAV is ahead in
the human's lane (its centre within `LANE_HALF_WIDTH` of the human's path, heading along it,
at most `AHEAD_M` in front), else to `cav_move`.
Pure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from mainframe.roadmap import Path
from vehicle_agent.bodies import body_gap, corners
from vehicle_agent.car import LAB_CAR

LANE_HALF_WIDTH = 0.08  # [m] a CAV centre this near the human's path is in its lane …
HEADING_MAX = 0.6  # [rad] … heading along it …
AHEAD_M = 1.5  # [m] … and ahead of it by at most this: the human follows it
REACH = LAB_CAR.length + LAB_CAR.width  # [m] centres further apart cannot be closer than …
NEAR_M = 1.0  # [m] … this: such instants are not compared (a gap of inf: never this near)


@dataclass
class HumanGaps:
    """The least body gaps [m] between a human car and a CAV (inf: never near)."""

    cav_move: float = math.inf  # the CAV crossed, merged in front or closed from behind
    following: float = math.inf  # the human behind the CAV in its lane


def human_gaps(slots: dict[int, dict[str, tuple[float, float, float]]],
               humans: dict[str, Path], cavs: set[str]) -> HumanGaps:
    """`slots`: grid instant → body → (x, y, yaw); `humans`: human body → its path."""
    out = HumanGaps()
    hints: dict[str, float | None] = dict.fromkeys(humans)
    for k in sorted(slots):
        bodies = slots[k]
        for h, path in humans.items():
            if h not in bodies:
                continue
            xh, yh, ah = bodies[h]
            own = path.project(xh, yh, ah, hint=hints[h])
            hints[h] = own.s
            for c in cavs:
                if c not in bodies:
                    continue
                xc, yc, ac = bodies[c]
                if math.hypot(xc - xh, yc - yh) - REACH > NEAR_M:
                    continue
                g = body_gap(corners(xh, yh, ah), corners(xc, yc, ac))
                pr = path.project(xc, yc, ac, hint=own.s, window=(0.1, AHEAD_M))
                ahead = path.delta(own.s, pr.s) if path.closed else pr.s - own.s
                in_lane = (pr.distance <= LANE_HALF_WIDTH and abs(pr.heading_error) < HEADING_MAX
                           and 0.0 < ahead <= AHEAD_M)
                if in_lane:
                    out.following = min(out.following, g)
                else:
                    out.cav_move = min(out.cav_move, g)
    return out
