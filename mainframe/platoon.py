"""String stability of a platoon from its measured speeds. Pure.

A platoon is a car with a scenario `disturbance` and the chain of cars that follow it
(`follow.leader`). Each member's dip is how far its speed fell below where it cruised (its
median over the `BEFORE_S` before the disturbance) until `AFTER_S` after it ended; its noise
is how far its speed strayed from that median while it cruised. The amplification ratio of
a member is its dip over its predecessor's, counted where the larger dip of the two is more
than `VISIBLE` times the larger noise (further back, the disturbance has died out into the
measurement's scatter, ±0.02–0.03 m/s, and a ratio of two noises says nothing). A platoon
is string stable when every counted ratio is below 1: the disturbance shrinks as it travels
back.
"""

from __future__ import annotations

import statistics
from bisect import bisect_left
from typing import Any

from mainframe.scenario import Scenario
from mainframe.traffic import Sample

NS = 1_000_000_000
BEFORE_S = 4.0  # [s] the cruise speed: the median over this long before the disturbance
AFTER_S = 10.0  # [s] a member's dip is looked for until this long after it ends
VISIBLE = 2.0  # a dip this many times the cruise's scatter stands out of it


def members(scenario: Scenario, leader: str) -> list[str]:
    """`leader` and the cars that follow it, in order back along the platoon."""
    chain, ahead = [leader], {v.follow.leader: v.id for v in scenario.spec.vehicles
                              if v.follow is not None}
    while chain[-1] in ahead and ahead[chain[-1]] not in chain:
        chain.append(ahead[chain[-1]])
    return chain


def string_stability(scenario: Scenario, bodies: dict[str, list[Sample]], epoch_ns: int
                     ) -> dict[str, Any] | None:
    """The first disturbed platoon's members, dips [m/s] and ratios; None if there is none."""
    lead = next((v for v in scenario.spec.vehicles if v.disturbance is not None), None)
    if lead is None or lead.disturbance is None:
        return None
    d = lead.disturbance
    t0 = epoch_ns + int(d.at_s * NS)
    t1 = t0 + int((d.for_s + AFTER_S) * NS)
    chain = members(scenario, lead.id)
    dips: list[float | None] = []
    noise: list[float | None] = []
    for car in chain:
        samples = bodies.get(f"car{car}", [])
        before = [s[4] for s in samples[bisect_left(samples, (t0 - int(BEFORE_S * NS),)):
                                        bisect_left(samples, (t0,))]]
        after = [s[4] for s in samples[bisect_left(samples, (t0,)):bisect_left(samples, (t1,))]]
        cruise = statistics.median(before) if before else None
        dips.append(cruise - min(after) if cruise is not None and after else None)
        noise.append(max(abs(v - cruise) for v in before) if cruise is not None else None)
    ratios: list[float | None] = []
    for k in range(1, len(chain)):
        a, b, na, nb = dips[k - 1], dips[k], noise[k - 1], noise[k]
        if a is None or b is None or na is None or nb is None or a <= 0.0:
            ratios.append(None)
            continue
        ratios.append(b / a if max(a, b) > VISIBLE * max(na, nb) else None)
    known = [r for r in ratios if r is not None]
    return {"members": chain, "dip_m_s": dips, "noise_m_s": noise, "ratios": ratios,
            "amplification_ratio": max(known) if known else None,
            "last_over_first": dips[-1] / dips[0] if len(dips) > 1 and dips[0] and
            dips[-1] is not None else None}
