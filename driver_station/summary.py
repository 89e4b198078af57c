"""A driving session's summary: duration, distance, speed profile, stops, the smallest gap to
another car, near misses, time in each control zone. Pure: computed from the session's
samples (read from its MCAP by `driver_station.sessionlog`) and the road map.

Definitions, chosen to match the experiment results (`mainframe.results`):
- speed: the car's own (its agent's status, the wheel speed); from the poses if there is none;
- a stop: the speed falling below 0.02 m/s after moving faster than 0.05 m/s;
- gap: between car bodies as oriented rectangles (0 when they touch), from mocap poses;
- near miss: an episode with the gap below `CLOSE_GAP`, or below `NEAR_MISS_GAP` while closing
  with a time to collision under `NEAR_MISS_TTC`; contact (gap 0) is a collision instead;
  an episode ends after `EPISODE_END_S` without the condition;
- in a control zone: the front bumper between the zone's entry and exit along one of its
  paths, the rear axle within `ZONE_LANE` of that path and heading along it.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from collections import deque
from dataclasses import dataclass, field
from typing import Any

from mainframe.roadmap import RoadMap
from mainframe.traffic import MOVING_SPEED, STOP_SPEED
from vehicle_agent.bodies import FRONT_OFFSET, body_gap, corners
from vehicle_agent.car import LAB_CAR

NS = 1_000_000_000
SAMPLE_NS = 20_000_000  # own poses are looked at 50 times a second
NEAR_MISS_GAP = 0.10  # [m] (2.5 m full scale) ...
NEAR_MISS_TTC = 0.5  # [s] ... with a time to collision below this (passing does not count)
CLOSE_GAP = 0.03  # [m] (0.75 m full scale) a near miss whatever the speeds
EPISODE_END_S = 1.0  # [s]
CLOSING_WINDOW_NS = 200_000_000  # closing speed from the gap's change over this long
POSE_MATCH_NS = 100_000_000  # another car's pose counts if at most this old
ZONE_LANE = 0.10  # [m]
PROFILE_BIN_S = 5.0  # [s] speed profile bins

Pose = tuple[int, float, float, float]  # t_ns, x [m], y [m], yaw [rad]


@dataclass
class SessionData:
    """What a session recorded, in time order."""

    car: str
    meta: dict[str, str] = field(default_factory=dict)
    own: list[Pose] = field(default_factory=list)
    others: dict[str, list[Pose]] = field(default_factory=dict)  # car id → poses
    status: list[tuple[int, float, str]] = field(default_factory=list)  # t_ns, v, mode
    commands: list[tuple[int, float, float, bool, str]] = field(default_factory=list)
    estops: list[tuple[int, bool]] = field(default_factory=list)  # t_ns, engaged


@dataclass
class Series:
    """What the plot shows (times in s from the session's start)."""

    speed: list[tuple[float, float]] = field(default_factory=list)
    commanded: list[tuple[float, float]] = field(default_factory=list)
    gap: list[tuple[float, float]] = field(default_factory=list)  # nearest other car
    zones: dict[str, list[tuple[float, float]]] = field(default_factory=dict)
    stops: list[float] = field(default_factory=list)
    near_misses: list[float] = field(default_factory=list)
    collisions: list[float] = field(default_factory=list)
    track: list[tuple[float, float, float]] = field(default_factory=list)  # t, x [m], y [m]


def summarize(data: SessionData, road: RoadMap | None) -> tuple[dict[str, Any], Series]:
    """The summary (JSON-ready) and the series behind it."""
    meta = data.meta
    t0 = _int(meta.get("start_ns")) or _first_time(data)
    t1 = _int(meta.get("end_ns")) or _last_time(data)
    ser = Series()
    own = _resample(data.own)
    ser.track = [((t - t0) / NS, x, y) for t, x, y, _ in own]
    speed = [(t, v) for t, v, _ in data.status] or _pose_speed(own)
    ser.speed = [((t - t0) / NS, v) for t, v in speed]
    ser.commanded = [((t - t0) / NS, s if d else 0.0) for t, s, _, d, _ in data.commands]
    stops = _stops(speed)
    ser.stops = [(t - t0) / NS for t in stops]
    gaps, near, coll, min_gap, min_car = _gaps(own, data.others)
    ser.gap = [((t - t0) / NS, g) for t, g in gaps]
    ser.near_misses = [(t - t0) / NS for t in near]
    ser.collisions = [(t - t0) / NS for t in coll]
    zones = _zones(own, road) if road is not None else {}
    ser.zones = {z: [((a - t0) / NS, (b - t0) / NS) for a, b in spans]
                 for z, spans in zones.items()}
    values = [v for _, v in speed]
    moving = [v for v in values if abs(v) > MOVING_SPEED]
    duration = max(0.0, (t1 - t0) / NS)
    summary: dict[str, Any] = {
        "car": data.car,
        "station": meta.get("station", ""),
        "driver": meta.get("driver", ""),
        "scenario": meta.get("scenario", ""),
        "input": meta.get("input", ""),
        "map": meta.get("map", ""),
        "start_ns": t0,
        "end_ns": t1,
        "duration_s": round(duration, 3),
        "distance_m": round(_distance(data.own), 3),
        "speed": {
            "mean": _round(sum(values) / len(values)) if values else None,
            "max": _round(max(values)) if values else None,
            "p95": _round(_quantile(values, 0.95)) if values else None,
            "moving_mean": _round(sum(moving) / len(moving)) if moving else None,
        },
        "speed_profile": _profile(speed, t0, t1),
        "stops": len(stops),
        "min_gap_m": _round(min_gap) if math.isfinite(min_gap) else None,
        "min_gap_car": min_car,
        "near_misses": len(near),
        "collisions": len(coll),
        "zones": {z: {"time_s": round(sum(b - a for a, b in spans) / NS, 3),
                      "entries": len(spans)} for z, spans in zones.items()},
        "manual_s": round(_manual_time(data.status), 3),
        "commands": len(data.commands),
        "command_rate_hz": round(len(data.commands) / duration, 2) if duration > 0 else 0.0,
        "estops": sum(1 for _, engaged in data.estops if engaged),
        "truncated": meta.get("truncated") == "true",
    }
    return summary, ser


def format_summary(s: dict[str, Any]) -> str:
    """The summary as a few human-readable lines."""

    def f(x: Any, spec: str = ".3f") -> str:
        return "-" if x is None else format(x, spec)

    sp = s["speed"]
    lines = [
        f"session: car {s['car']}, station {s['station'] or '-'}, driver "
        f"{s['driver'] or '-'}, scenario {s['scenario'] or '-'}, input {s['input'] or '-'}",
        f"duration {s['duration_s']:.1f} s, distance {s['distance_m']:.2f} m, in manual "
        f"{s['manual_s']:.1f} s, {s['commands']} commands ({s['command_rate_hz']:.1f} Hz), "
        f"e-stops {s['estops']}",
        f"speed [m/s]: mean {f(sp['mean'])}, moving mean {f(sp['moving_mean'])}, "
        f"p95 {f(sp['p95'])}, max {f(sp['max'])}",
        "speed profile [m/s, mean per 5 s]: " + (" ".join(
            f(b["mean"], ".2f") for b in s["speed_profile"]) or "-"),
        f"stops {s['stops']}; min gap to another car {f(s['min_gap_m'])} m"
        + (f" (car {s['min_gap_car']})" if s["min_gap_car"] else "")
        + f"; near misses {s['near_misses']}; collisions {s['collisions']}",
    ]
    if s.get("truncated"):
        lines.append("(the session file ends early: its station was killed; read up to its "
                     "last complete chunk)")
    zones = s["zones"]
    lines.append("control zones: " + (", ".join(
        f"{z} {v['time_s']:.1f} s ({v['entries']} pass{'es' if v['entries'] != 1 else ''})"
        for z, v in sorted(zones.items())) or "-"))
    return "\n".join(lines)


# --- pieces ---------------------------------------------------------------------------
def _int(s: str | None) -> int:
    try:
        return int(s) if s else 0
    except ValueError:
        return 0


def _round(x: float) -> float:
    return round(x, 4)


def _first_time(d: SessionData) -> int:
    ts = [x[0][0] for x in (d.own, d.status, d.commands) if x]
    return min(ts) if ts else 0


def _last_time(d: SessionData) -> int:
    ts = [x[-1][0] for x in (d.own, d.status, d.commands) if x]
    return max(ts) if ts else 0


def _resample(poses: list[Pose]) -> list[Pose]:
    out: list[Pose] = []
    for p in poses:
        if not out or p[0] - out[-1][0] >= SAMPLE_NS:
            out.append(p)
    return out


def _pose_speed(poses: list[Pose]) -> list[tuple[int, float]]:
    out = []
    for i in range(1, len(poses)):
        a, b = poses[max(0, i - 5)], poses[i]
        dt = (b[0] - a[0]) / NS
        if dt > 0:
            out.append((b[0], math.hypot(b[1] - a[1], b[2] - a[2]) / dt))
    return out


def _distance(poses: list[Pose], step: float = 0.01) -> float:
    """Path length, counting a move only once it exceeds `step` [m] (mocap noise does not
    add up while standing)."""
    if not poses:
        return 0.0
    total, ax, ay = 0.0, poses[0][1], poses[0][2]
    for _, x, y, _ in poses:
        d = math.hypot(x - ax, y - ay)
        if d >= step:
            total += d
            ax, ay = x, y
    return total


def _stops(speed: list[tuple[int, float]]) -> list[int]:
    out, moving = [], False
    for t, v in speed:
        if abs(v) > MOVING_SPEED:
            moving = True
        elif abs(v) < STOP_SPEED and moving:
            out.append(t)
            moving = False
    return out


def _quantile(values: list[float], q: float) -> float:
    s = sorted(values)
    return s[min(len(s) - 1, int(q * len(s)))]


def _profile(speed: list[tuple[int, float]], t0: int, t1: int) -> list[dict[str, float]]:
    bins: dict[int, list[float]] = {}
    for t, v in speed:
        if t0 <= t <= t1:
            bins.setdefault(int((t - t0) / NS // PROFILE_BIN_S), []).append(v)
    return [{"from_s": k * PROFILE_BIN_S, "to_s": (k + 1) * PROFILE_BIN_S,
             "mean": round(sum(vs) / len(vs), 3), "max": round(max(vs), 3)}
            for k, vs in sorted(bins.items())]


def _manual_time(status: list[tuple[int, float, str]]) -> float:
    total = 0.0
    for (t, _, mode), (t2, _, _) in zip(status, status[1:], strict=False):
        if mode == "manual":
            total += min(0.5, (t2 - t) / NS)
    return total


def _at(poses: list[Pose], times: list[int], t: int) -> Pose | None:
    """The latest pose at or before t (within POSE_MATCH_NS)."""
    i = bisect_right(times, t) - 1
    if i < 0 or t - times[i] > POSE_MATCH_NS:
        return None
    return poses[i]


def _gaps(own: list[Pose], others: dict[str, list[Pose]]
          ) -> tuple[list[tuple[int, float]], list[int], list[int], float, str]:
    """(nearest-gap series, near-miss times, collision times, min gap, its car)."""
    times = {c: [p[0] for p in ps] for c, ps in others.items()}
    series: list[tuple[int, float]] = []
    near: list[int] = []
    coll: list[int] = []
    min_gap, min_car = math.inf, ""
    history: dict[str, deque[tuple[int, float]]] = {c: deque() for c in others}
    episode: dict[str, tuple[int, bool] | None] = {c: None for c in others}  # last t, contact
    # body points lie within this of the rear axle: the gap is at least distance − 2 × this
    radius = math.hypot(FRONT_OFFSET, LAB_CAR.width / 2)
    for t, x, y, yaw in own:
        nearest = math.inf
        mine = corners(x, y, yaw)
        for c, poses in others.items():
            o = _at(poses, times[c], t)
            ep = episode[c]
            if ep is not None and (t - ep[0]) / NS > EPISODE_END_S:
                (coll if ep[1] else near).append(ep[0])
                episode[c] = None
            if o is None:
                history[c].clear()
                continue
            apart = math.hypot(o[1] - x, o[2] - y) - 2 * radius
            if apart > NEAR_MISS_GAP:  # far: only the nearest car's exact gap matters
                history[c].clear()
                if apart >= nearest:
                    continue
            g = body_gap(mine, corners(o[1], o[2], o[3]))
            nearest = min(nearest, g)
            if g < min_gap:
                min_gap, min_car = g, c
            h = history[c]
            h.append((t, g))
            while h and t - h[0][0] > CLOSING_WINDOW_NS:
                h.popleft()
            dt = (t - h[0][0]) / NS
            closing = (h[0][1] - g) / dt if dt > 0.05 else 0.0
            risky = g <= CLOSE_GAP or (g <= NEAR_MISS_GAP and closing > 0.0
                                       and g / closing < NEAR_MISS_TTC)
            if risky or g == 0.0:
                prev = episode[c]
                episode[c] = (t, g == 0.0 or (prev is not None and prev[1]))
        if math.isfinite(nearest):
            series.append((t, nearest))
    for ep in episode.values():
        if ep is not None:
            (coll if ep[1] else near).append(ep[0])
    return series, sorted(near), sorted(coll), min_gap, min_car


def _zones(own: list[Pose], road: RoadMap) -> dict[str, list[tuple[int, int]]]:
    """Per zone, the [entry, exit] times [ns] of the own car's passes."""
    hints: dict[tuple[str, str], float | None] = {}
    spans: dict[str, list[tuple[int, int]]] = {z: [] for z in road.zones}
    open_since: dict[str, tuple[int, int] | None] = {z: None for z in road.zones}
    for t, x, y, yaw in own:
        for zid, zone in road.zones.items():
            inside = False
            for pid, zp in zone.paths.items():
                path = road.paths[pid]
                pr = path.project(x, y, yaw, hint=hints.get((zid, pid)))
                hints[(zid, pid)] = pr.s if pr.distance < 0.3 else None
                if pr.distance > ZONE_LANE or abs(pr.heading_error) > math.pi / 2:
                    continue
                front = pr.s + FRONT_OFFSET
                local = (front - zp.entry_s) % path.length if path.closed else front - zp.entry_s
                if 0.0 <= local <= zp.length:
                    inside = True
                    break
            cur = open_since[zid]
            joined = cur is not None and t - cur[1] <= 5 * SAMPLE_NS
            if inside and joined and cur is not None:
                open_since[zid] = (cur[0], t)
            elif inside:
                if cur is not None:
                    spans[zid].append(cur)
                open_since[zid] = (t, t)
            elif cur is not None and not joined:
                spans[zid].append(cur)
                open_since[zid] = None
    for zid, span in open_since.items():
        if span is not None:
            spans[zid].append(span)
    return {z: [s for s in ss if s[1] > s[0]] for z, ss in spans.items()}
