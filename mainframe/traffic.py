"""What got through the zones: every vehicle's passes, CAVs and human cars alike.

A fleet's CAV share changes which cars are coordinated, not how many must get through, so
mixed traffic is scored over all of them. Each vehicle's passes are its first `passes` laps
of the zones on its path (its scenario's count), found in its measured samples: the front
bumper crossing the zone's entry, then its exit. Per pass: travel time, delay over the
free-flow time (S at vmax, a stretch under a lower limit at that limit), stops inside, and the
energy ½∫u² achieved (mainframe/energy.py). Over the run: how far any CAV's measured speed
went above a lower limit while its front was on that stretch. Pure.
"""

from __future__ import annotations

import math
import statistics
from bisect import bisect_left
from dataclasses import dataclass
from typing import Any

from mainframe import energy
from mainframe.roadmap import Path
from mainframe.scenario import Scenario
from mainframe.zone import ZonePath
from vehicle_agent.bodies import FRONT_OFFSET

NS = 1_000_000_000
STOP_SPEED = 0.02  # [m/s] below this a car has stopped ...
MOVING_SPEED = 0.05  # [m/s] ... once it has moved faster than this (no chatter at rest)

Sample = tuple[int, float, float, float, float]  # t_ns, x, y, yaw, v


@dataclass(frozen=True, slots=True)
class Pass:
    vehicle: str
    zone: str
    human: bool
    t_in: int  # [ns] front bumper over the entry
    t_out: int  # [ns] … over the exit
    free_s: float  # [s] the zone at vmax
    stops: int
    energy: float | None  # [m²/s³]

    @property
    def travel_s(self) -> float:
        return (self.t_out - self.t_in) / NS


def crossing(samples: list[Sample], path: Path, target: float, t_from: int) -> int | None:
    """When the front bumper first passes path s = `target` after `t_from` (interpolated)."""
    i = bisect_left(samples, (t_from,))
    hint: float | None = None
    prev: tuple[int, float] | None = None
    for t, x, y, yaw, _ in samples[i:]:
        pr = path.project(x, y, yaw, hint=hint)
        hint = pr.s
        ahead = path.delta(target, pr.s + FRONT_OFFSET) if path.closed else (
            pr.s + FRONT_OFFSET - target)
        if prev is not None and prev[1] < 0.0 <= ahead and ahead - prev[1] < 1.0:
            frac = -prev[1] / (ahead - prev[1])
            return round(prev[0] + frac * (t - prev[0]))
        prev = (t, ahead)
    return None


def stops(samples: list[Sample], t_from: int, t_to: int) -> int:
    """Stops between t_from and t_to: the speed falling below STOP_SPEED after moving."""
    count, moving = 0, False
    for t, *_, v in samples:
        if t < t_from or t > t_to:
            continue
        if v > MOVING_SPEED:
            moving = True
        elif v < STOP_SPEED and moving:
            count += 1
            moving = False
    return count


def free_time(zp: ZonePath, vmax: float) -> float:
    """[s] a zone's path at vmax, its stretches under a lower limit at that limit."""
    limited = [(sb - sa, min(lim, vmax)) for sa, sb, lim in zp.speed_limits]
    return (zp.length - sum(d for d, _ in limited)) / vmax + sum(d / v for d, v in limited)


def limit_excess(scenario: Scenario, bodies: dict[str, list[Sample]]) -> float | None:
    """[m/s] the most any CAV's measured speed exceeded a lower speed limit while its front
    was on that stretch (negative: it stayed below); None if no CAV drives a limited path."""
    worst: float | None = None
    for v in scenario.spec.vehicles:
        path = scenario.road.paths[v.path]
        if v.human or not path.speed_limits():
            continue
        hint: float | None = None
        for _, x, y, yaw, speed in bodies.get(f"car{v.id}", []):
            hint = path.project(x, y, yaw, hint=hint).s
            lim = path.speed_limit_at(hint + FRONT_OFFSET)
            if lim != math.inf and (worst is None or speed - lim > worst):
                worst = speed - lim
    return worst


def passes(scenario: Scenario, bodies: dict[str, list[Sample]]) -> list[Pass]:
    """Every vehicle's completed passes, in its order along its path."""
    road, vmax = scenario.road, scenario.limits.vmax
    out: list[Pass] = []
    for v in scenario.spec.vehicles:
        samples = bodies.get(f"car{v.id}", [])
        path = road.paths[v.path]
        zones = sorted(((zp.entry_s, zid, zp) for zid, z in road.zones.items()
                        if (zp := z.paths.get(v.path))), key=lambda z: z[0])
        laps = v.passes if path.closed else 1
        t = samples[0][0] if samples else 0
        for entry, zid, zp in (z for _ in range(laps) for z in zones):
            t_in = crossing(samples, path, entry, t) if samples else None
            t_out = crossing(samples, path, path.wrap(entry + zp.length), t_in) \
                if t_in is not None else None
            if t_in is None or t_out is None:
                break  # no more passes in its samples (a soak's cars lap thousands of times)
            lo, hi = bisect_left(samples, (t_in - 2 * NS,)), bisect_left(samples,
                                                                          (t_out + 2 * NS,))
            got = energy.achieved([(s[0], s[4]) for s in samples[lo:hi]], t_in, t_out)
            out.append(Pass(v.id, zid, v.human, t_in, t_out, free_time(zp, vmax),
                            stops(samples, t_in, t_out), got[0] if got else None))
            t = t_out
    return out


def _figures(ps: list[Pass], epoch_ns: int) -> dict[str, Any]:
    """Throughput (per minute, from the run's epoch to the last exit), travel time, delay,
    stops and energy over `ps`."""
    if not ps:
        return {"passes": 0, "throughput_per_min": None, "mean_travel_time_s": None,
                "mean_delay_s": None, "stops": 0, "energy_mean": None}
    window_min = (max(p.t_out for p in ps) - epoch_ns) / NS / 60.0
    energies = [p.energy for p in ps if p.energy is not None]
    return {
        "passes": len(ps),
        "throughput_per_min": len(ps) / window_min if window_min > 0 else None,
        "mean_travel_time_s": statistics.fmean(p.travel_s for p in ps),
        "mean_delay_s": statistics.fmean(p.travel_s - p.free_s for p in ps),
        "stops": sum(p.stops for p in ps),
        "energy_mean": statistics.fmean(energies) if energies else None,
    }


def traffic(scenario: Scenario, bodies: dict[str, list[Sample]], epoch_ns: int
            ) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """(the summary's traffic figures, one row per zone) over every vehicle's passes."""
    ps = passes(scenario, bodies)
    whole = _figures(ps, epoch_ns)
    summary = {"throughput_per_min": whole["throughput_per_min"],
               "mean_travel_time_s": whole["mean_travel_time_s"],
               "mean_delay_s": whole["mean_delay_s"],
               "stops_all": whole["stops"],
               "energy_all_mean": whole["energy_mean"],
               "limit_excess_max": limit_excess(scenario, bodies)}
    zones = [{"zone": zid, "kind": z.kind, **_figures([p for p in ps if p.zone == zid],
                                                      epoch_ns)}
             for zid, z in scenario.road.zones.items()]
    return summary, zones
