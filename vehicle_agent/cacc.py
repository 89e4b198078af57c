"""Cooperative adaptive cruise control: a platoon member's car-following law. Pure.

    a = k_a a_lead + k_p (gap − s0 − h v) + k_d (v_lead − v)

with the gap and the leader's speed as the car measures them (the mocap scene: its "radar")
and the leader's commanded acceleration from its V2V state — the feed-forward that lets a
short time headway h stay string stable (a disturbance shrinks along the platoon). Without
a fresh V2V state the feed-forward is dropped and the law is ACC (k_a = 0). A free road (no
car ahead in reach) drives at the desired speed. Gains after Milanés & Shladover (Transp.
Res. C 48, 2014), tuned on the emulated cars (docs/city.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class CaccGains:
    k_p: float = 0.45  # [1/s²] on the spacing error
    k_d: float = 0.25  # [1/s] on the speed difference
    k_a: float = 1.0  # [-] on the leader's acceleration (V2V)
    k_free: float = 0.5  # [1/s] towards the desired speed on a free road
    a_max: float = 0.45  # [m/s²]
    a_min: float = -1.0  # [m/s²] the hardest it asks for (the AEB is below it)


def acceleration(gap: float, v: float, v_lead: float, a_lead: float | None, headway: float,
                 standstill: float, v_des: float, g: CaccGains = CaccGains()) -> float:
    """[m/s²] the law's acceleration; `a_lead` None: no fresh V2V state (ACC); `gap` inf:
    nobody ahead in reach."""
    free = g.k_free * (v_des - v)
    if gap == math.inf:
        a = free
    else:
        a = g.k_p * (gap - standstill - headway * v) + g.k_d * (v_lead - v)
        if a_lead is not None:
            a += g.k_a * a_lead
        a = min(a, free)
    return min(max(a, g.a_min), g.a_max)
