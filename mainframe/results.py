"""A run's results, computed from its MCAP log alone: the motion-capture poses and the
mainframe's events — what a lab with real cars has, so a physical car's run gives the same file.

Both modes write the same log, so `hil` and `sim` are measured by the same code. Speeds come
from the poses as the paper takes them from VICON: differences of positions (over ±0.1 s, so
the cameras' 0.5 mm noise costs ≈ 3.5 mm/s). Per vehicle and zone pass: minimum and mean speed
inside the control zone (a vehicle's vavg is the mean over all the time it spent in control
zones), the planned exit time (the coordinator's tf) against the achieved one (when the front
bumper crossed the zone exit), plan compute time; over the run: stops (a speed falling below
0.02 m/s after moving), collisions and the minimum gap between car bodies (oriented
rectangles). Where emulators published ground truth, the same figures from it are the
summary's `truth`: a check on the measurement, not the measurement.
"""

from __future__ import annotations

import itertools
import math
import statistics
from bisect import bisect_left
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mainframe import energy
from mainframe.feasibility import feasible_set
from mainframe.human_gaps import human_gaps
from mainframe.platoon import string_stability
from mainframe.scenario import Scenario
from mainframe.traffic import STOP_SPEED, Sample, crossing, stops, traffic
from minicity import runlog
from minicity.geometry import quaternion_yaw
from schemas import codec
from schemas.aerial import CommandResult
from schemas.keys import (
    DRONE_RESULT,
    MAINFRAME_STATUS,
    MOCAP,
    RUN_CONTROL,
    TRUTH,
    ZONE_EVENT,
    Keys,
)
from schemas.mainframe import MainframeStatus, PlanAnswerMsg, RunControl, ZoneEvent
from schemas.vehicle import MocapPose, TruthPose
from vehicle_agent.bodies import body_gap, corners
from vehicle_agent.car import LAB_CAR

NS = 1_000_000_000
SLOT_NS = 10_000_000  # truth is compared between cars every 10 ms, interpolated to that grid
MAX_SAMPLE_GAP_NS = 100_000_000  # no interpolation across a longer gap in a body's poses
SPEED_HALF_NS = 100_000_000  # speed from the positions this long before and after a pose
# the summary's figures recomputed from the emulators' truth
TRUTH_CHECK = ("vmin", "vavg", "exit_time_rmse_pct", "speed_error_max", "stops", "collisions",
               "min_gap_m", "human_gap_min_m")




@dataclass
class RunLog:
    measured: dict[str, list[Sample]] = field(default_factory=dict)  # body → mocap, time order
    truth: dict[str, list[Sample]] = field(default_factory=dict)  # body → emulator truth
    events: list[ZoneEvent] = field(default_factory=list)
    messages: int = 0
    first_ns: int = 0
    last_ns: int = 0
    epoch_ns: int = 0  # the run's t = 0, from the runner's start message
    faults: list[tuple[int, str]] = field(default_factory=list)  # process faults injected
    drone_results: list[CommandResult] = field(default_factory=list)
    clock_ms: dict[str, float] = field(default_factory=dict)  # host → largest |clock offset|


def read_log(path: str | Path, prefix: str, t_from: int = 0, t_to: int = 1 << 62) -> RunLog:
    """Poses, truth and events under `prefix` logged in [t_from, t_to] (one run of several)."""
    keys = Keys(prefix)
    log = RunLog()
    truth: dict[str, list[Sample]] = defaultdict(list)
    poses: dict[str, list[tuple[int, float, float, float]]] = defaultdict(list)
    for _, channel, message in runlog.messages(path):
        if not t_from <= message.log_time <= t_to:
            continue
        log.messages += 1
        log.first_ns = log.first_ns or message.log_time
        log.last_ns = message.log_time
        topic = keys.topic_of(channel.topic)
        try:
            if topic is TRUTH:
                t: TruthPose = codec.decode(message.data, TruthPose)
                truth[t.body].append((t.header.stamp_ns, t.x, t.y, t.yaw, t.v))
            elif topic is MOCAP:
                m: MocapPose = codec.decode(message.data, MocapPose)
                if m.tracked:  # an occluded body's frame repeats its last pose
                    poses[m.body].append((m.capture_ns, m.x, m.y,
                                          quaternion_yaw(m.qx, m.qy, m.qz, m.qw)))
            elif topic is ZONE_EVENT:
                log.events.append(codec.decode(message.data, ZoneEvent))
            elif topic is DRONE_RESULT:
                log.drone_results.append(codec.decode(message.data, CommandResult))
            elif topic is MAINFRAME_STATUS:
                st = codec.decode(message.data, MainframeStatus)
                for host, ms in st.clock_offsets_ms.items():
                    log.clock_ms[host] = max(log.clock_ms.get(host, 0.0), abs(ms))
            elif topic is RUN_CONTROL:
                run = codec.decode(message.data, RunControl)
                if run.command == "start":
                    log.epoch_ns = run.epoch_ns
                elif run.command == "fault" and not run.reason.startswith("link "):
                    log.faults.append((run.header.stamp_ns, run.reason))  # a process's
        except ValueError:
            continue  # the log keeps garbage too; results ignore it
    log.truth = {b: sorted(s) for b, s in truth.items()}
    log.measured = {b: with_speed(sorted(set(p))) for b, p in poses.items()}
    return log


def samples_of(log: RunLog) -> dict[str, list[Sample]]:
    """Every body's measured samples — its emulator's truth for a body the cameras never
    saw (a log without a mocap bridge)."""
    return {**log.truth, **log.measured}


def with_speed(poses: list[tuple[int, float, float, float]],
               half_ns: int = SPEED_HALF_NS) -> list[Sample]:
    """Samples with the speed from the positions `half_ns` before and after each (fewer at a
    gap: a dropout or a blackout is not bridged)."""
    out: list[Sample] = []
    lo = hi = 0
    last = len(poses) - 1
    for t, x, y, yaw in poses:
        while poses[lo][0] < t - half_ns:
            lo += 1
        while hi < last and poses[hi + 1][0] <= t + half_ns:
            hi += 1
        a, b = poses[lo], poses[hi]
        dt = (b[0] - a[0]) / NS
        v = math.hypot(b[1] - a[1], b[2] - a[2]) / dt if dt > 0 else 0.0
        out.append((t, x, y, yaw, v))
    return out


def on_grid(samples: list[Sample]) -> dict[int, tuple[float, float, float]]:
    """A body's (x, y, yaw) at every multiple of SLOT_NS within its samples, interpolated
    linearly between the two around it. Each emulator publishes truth at its own rate and
    phase; on one grid, every pair of bodies is compared at the same instants."""
    out: dict[int, tuple[float, float, float]] = {}
    for (t0, x0, y0, a0, _), (t1, x1, y1, a1, _) in itertools.pairwise(samples):
        if not 0 < t1 - t0 <= MAX_SAMPLE_GAP_NS:
            continue
        k = -(-t0 // SLOT_NS)  # the first grid instant at or after t0
        while k * SLOT_NS < t1:
            f = (k * SLOT_NS - t0) / (t1 - t0)
            out[k] = (x0 + f * (x1 - x0), y0 + f * (y1 - y0),
                      a0 + f * math.remainder(a1 - a0, math.tau))
            k += 1
    return out


def grid(truth: dict[str, list[Sample]]) -> dict[int, dict[str, tuple[float, float, float]]]:
    """Grid instant → body → (x, y, yaw): every body on one grid (`on_grid`)."""
    slots: dict[int, dict[str, tuple[float, float, float]]] = defaultdict(dict)
    for body, samples in truth.items():
        for k, pose in on_grid(samples).items():
            slots[k][body] = pose
    return slots


def gaps(truth: dict[str, list[Sample]]) -> tuple[float, int]:
    """(minimum gap between any two bodies [m], collisions: pairs starting to overlap)."""
    slots = grid(truth)
    min_gap, collisions = math.inf, 0
    touching: set[tuple[str, str]] = set()
    reach = LAB_CAR.length + LAB_CAR.width  # centres further apart cannot be closer than ...
    for slot in sorted(slots):
        cars = sorted(slots[slot].items())
        now_touching: set[tuple[str, str]] = set()
        for i in range(len(cars)):
            bi, (xi, yi, ai) = cars[i]
            for j in range(i + 1, len(cars)):
                bj, (xj, yj, aj) = cars[j]
                centre = math.hypot(xi - xj, yi - yj)
                if centre - reach > min_gap:
                    continue
                g = body_gap(corners(xi, yi, ai), corners(xj, yj, aj))
                min_gap = min(min_gap, g)
                if g == 0.0:
                    now_touching.add((bi, bj))
        collisions += len(now_touching - touching)
        touching = now_touching
    return min_gap, collisions


# --- per vehicle ------------------------------------------------------------------------------
def _energy(p: dict[str, Any], samples: list[Sample], t_in: int, t_out: int,
            ans: PlanAnswerMsg | None) -> None:
    """A pass's energy achieved (and planned) and, with a plan, its largest speed error and
    the speed the car really entered with (mainframe/energy.py)."""
    lo = bisect_left(samples, (t_in - 2 * NS,))
    hi = bisect_left(samples, (t_out + 2 * NS,))
    speeds = [(t, v) for t, *_, v in samples[lo:hi]]
    got = energy.achieved(speeds, t_in, t_out)
    p["energy_actual"], p["u_abs_max"] = got if got else (None, None)
    if ans is None:
        return
    if p.get("replans"):  # the pass was no one plan: its error against the last, from its start
        p["speed_error_max"] = energy.speed_error_max(speeds, ans.t0_ns, ans.a, ans.b, ans.c,
                                                      max(t_in, ans.t0_ns), t_out)
        return
    p["energy_planned"] = energy.planned(ans.a, ans.b, p["planned_T_s"])
    p["speed_error_max"] = energy.speed_error_max(speeds, ans.t0_ns, ans.a, ans.b, ans.c,
                                                  t_in, t_out)
    at_entry = [v for t, v in energy.smoothed(speeds) if t >= t_in]
    p["entry_v_achieved"] = at_entry[0] if at_entry else None


def _replans(events: list[ZoneEvent], entry: int) -> list[ZoneEvent]:
    """The plans a car got from inside the zone after its entry at `events[entry]`, up to
    its exit (ALGORITHM.md §8): the pass's last plan is the one it followed out."""
    zone, out = events[entry].zone, []
    for e in events[entry + 1:]:
        if e.zone == zone and e.kind == "exit":
            break
        if e.zone == zone and e.kind == "plan" and e.plan is not None and e.plan.feasible:
            out.append(e)
    return out


def compute(scenario: Scenario, log: RunLog, mode: str, seed: int) -> dict[str, Any]:
    """The contract's results.json for one run: measured from the poses, checked on truth."""
    rows, summary = _score(scenario, log, samples_of(log))
    done_all = [e.t_ns for e in log.events if e.kind == "done"]
    summary.update({
        "messages_recorded": log.messages,
        "duration_s": ((max(done_all) if done_all else log.last_ns) - log.first_ns) / NS,
        "completed": len({e.vehicle for e in log.events if e.kind == "done"}),
        "measured_by": "mocap" if log.measured else "truth",
    })
    flow, zones = traffic(scenario, samples_of(log), log.epoch_ns)
    summary.update(flow)
    strings = string_stability(scenario, samples_of(log), log.epoch_ns)
    if strings is not None:
        summary["amplification_ratio"] = strings["amplification_ratio"]
    if log.truth and log.measured:
        _, check = _score(scenario, log, log.truth)
        summary["truth"] = {k: check[k] for k in TRUTH_CHECK if k in check}
    out: dict[str, Any] = {
        "scenario": scenario.name,
        "mode": mode,
        "controller": scenario.spec.controller,
        "seed": seed,
        "vehicles": rows,
        "zones": zones,
        "summary": summary,
    }
    if strings is not None:
        out["platoon"] = strings
    if any(d.deliver_to for d in scenario.spec.drones):
        out["delivery"] = delivery(log)
    if log.faults:
        out["process_faults"] = process_faults(log)
    if log.clock_ms:  # hil: how far each host's clock was off the mainframe's, at most
        out["clock_offsets_ms"] = {h: round(ms, 3) for h, ms in sorted(log.clock_ms.items())}
    return out


def _score(scenario: Scenario, log: RunLog, bodies: dict[str, list[Sample]]
           ) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """(per vehicle rows, the summary's figures) of the run as `bodies` saw it."""
    road = scenario.road
    by_vehicle: dict[str, list[ZoneEvent]] = defaultdict(list)
    for e in log.events:
        by_vehicle[e.vehicle].append(e)
    rows, errors_pct, plan_us = [], [], []
    for spec in scenario.spec.vehicles:
        if spec.human:  # not ours to score: its session report says how it was driven
            continue
        samples = bodies.get(f"car{spec.id}", [])
        events = sorted(by_vehicle.get(spec.id, []), key=lambda e: e.t_ns)
        path = road.paths[spec.path]
        passes = []
        zone_speeds: list[float] = []  # every pass's samples: a time-weighted mean
        plan, inside = None, ""  # the entry's plan; the zone the car is in
        for k, e in enumerate(events):
            if e.kind == "exit" and e.zone == inside:
                inside = ""
            elif e.kind == "plan" and e.plan is not None and e.plan.feasible:
                if e.zone != inside:  # one from inside belongs to the pass (`_replans`)
                    plan = e
            elif e.kind == "entry":
                inside = e.zone
                zp = road.zones[e.zone].paths[spec.path]
                t_in = crossing(samples, path, zp.entry_s, e.t_ns - 2 * NS) or e.t_ns
                t_out = crossing(samples, path, path.wrap(zp.entry_s + zp.length), t_in)
                speeds = [v for *_, v in samples[bisect_left(samples, (t_in,)):bisect_left(
                    samples, (t_out + 1,))]] if t_out else []
                zone_speeds.extend(speeds)
                p = {"zone": e.zone, "entry_s": (t_in - log.epoch_ns) / NS}
                ans = None
                if plan is not None and plan.plan is not None and plan.zone == e.zone:
                    ans = plan.plan
                    p["planned_exit_s"] = (ans.tf_ns - log.epoch_ns) / NS
                    p["planned_T_s"] = (ans.tf_ns - ans.t0_ns) / NS
                    p["entry_v"] = plan.v
                    p["binding"] = ans.binding
                    p["plan_us"] = ans.compute_us
                    fs = feasible_set(zp.length, plan.v, scenario.limits)
                    p["feasible_T_s"] = [list(iv) for iv in fs.intervals]
                    plan_us.append(ans.compute_us)
                    plan = None
                replans = _replans(events, k)
                p["replans"] = len(replans)
                if replans:  # planned from inside the zone: the car followed the last plan
                    ans = replans[-1].plan
                    assert ans is not None
                    p["planned_exit_s"] = (ans.tf_ns - log.epoch_ns) / NS
                    p["planned_T_s"] = (ans.tf_ns - ans.t0_ns) / NS
                    p["binding"] = ans.binding
                    plan_us += [r.plan.compute_us for r in replans if r.plan is not None]
                if t_out is not None:
                    p["actual_exit_s"] = (t_out - log.epoch_ns) / NS
                    if "planned_exit_s" in p:
                        err = (p["actual_exit_s"] - p["planned_exit_s"]) / p["planned_T_s"]
                        p["exit_error_pct"] = 100.0 * err
                        errors_pct.append(100.0 * err)
                    _energy(p, samples, t_in, t_out, ans if "planned_T_s" in p else None)
                if speeds:
                    p["vmin"], p["vavg"] = min(speeds), statistics.fmean(speeds)
                passes.append(p)
        start = samples[0][0] if samples else 0
        done = next((e.t_ns for e in events if e.kind == "done"), log.last_ns)
        first = passes[0] if passes else {}
        rows.append({
            "id": spec.id,
            "path": spec.path,
            "vmin": min((p["vmin"] for p in passes if "vmin" in p), default=None),
            "vavg": statistics.fmean(zone_speeds) if zone_speeds else None,
            "stops": stops(samples, start, done),
            "planned_exit_s": first.get("planned_exit_s"),
            "actual_exit_s": first.get("actual_exit_s"),
            "plan_us": first.get("plan_us"),
            "passes": passes,
        })
    cars = {b: t for b, t in bodies.items() if b.startswith("car")}
    min_gap, collisions = gaps(cars)
    vmins = [r["vmin"] for r in rows if r["vmin"] is not None]
    vavgs = [r["vavg"] for r in rows if r["vavg"] is not None]
    mixed: dict[str, float | None] = {}
    humans = {f"car{v.id}": road.paths[v.path] for v in scenario.spec.vehicles if v.human}
    if humans:  # how close the CAVs came to the people's cars (mainframe/human_gaps.py)
        hg = human_gaps(grid(cars), humans, set(cars) - set(humans))
        mixed = {"human_gap_min_m": None if hg.cav_move == math.inf else hg.cav_move,
                 "human_following_gap_min_m": None if hg.following == math.inf
                 else hg.following}
    return rows, {
        "vmin": min(vmins) if vmins else None,
        "vavg": statistics.fmean(vavgs) if vavgs else None,
        "exit_time_rmse_pct": math.sqrt(statistics.fmean([e * e for e in errors_pct]))
        if errors_pct else None,
        "stops": sum(r["stops"] for r in rows),
        "collisions": collisions,
        "min_gap_m": None if min_gap == math.inf else min_gap,
        "plan_us_mean": statistics.fmean(plan_us) if plan_us else None,
        "plan_us_max": max(plan_us) if plan_us else None,
        **_pass_means(rows),
        **mixed,
    }


def _pass_means(rows: list[dict[str, Any]]) -> dict[str, float | None]:
    """Over every pass of the run: mean energy planned and achieved, largest speed error and
    largest |u| achieved."""
    def values(key: str) -> list[float]:
        return [p[key] for r in rows for p in r["passes"] if p.get(key) is not None]

    planned, actual, errors, u = (values(k) for k in ("energy_planned", "energy_actual",
                                                      "speed_error_max", "u_abs_max"))
    return {"energy_planned": statistics.fmean(planned) if planned else None,
            "energy_actual": statistics.fmean(actual) if actual else None,
            "speed_error_max": max(errors) if errors else None,
            "u_abs_max": max(u) if u else None}


def process_faults(log: RunLog) -> list[dict[str, Any]]:
    """Per injected fault: when (s from the epoch), how long until the mainframe marked the
    car failed (agent faults) and until its car (an agent's, an emulator's) or every car had
    stopped (None: some never did)."""
    out = []
    for t, what in log.faults:
        action, _, process = what.partition(" ")
        car = process.removeprefix("agent").removeprefix("emulator")
        failed = next((e.t_ns for e in log.events if e.kind == "failed" and e.vehicle == car
                       and e.t_ns >= t), None) if process.startswith("agent") else None
        bodies = [f"car{car}"] if car != process else [
            b for b in samples_of(log) if b.startswith("car")]
        out.append({"fault": what, "at_s": (t - log.epoch_ns) / NS,
                    "detected_s": None if failed is None else (failed - t) / NS,
                    "stopped_s": _stopped(log, t, bodies)})
    return out


def _stopped(log: RunLog, t: int, bodies: list[str]) -> float | None:
    """[s] after t until every car of `bodies` is below STOP_SPEED (None: one never is), by
    its emulator's truth where there is one: the fault may have been the cameras'."""
    latest = t
    seen = {**log.measured, **log.truth}  # truth first: the fault may be the mocap bridge's
    for body in bodies:
        samples = seen.get(body, [])
        at = next((ts for ts, *_, v in samples if ts >= t and v < STOP_SPEED), None)
        if at is None:
            return None
        latest = max(latest, at)
    return (latest - t) / NS


def delivery(log: RunLog, tolerance_m: float = 0.1) -> dict[str, Any]:
    """The `delivery` mission's outcome: the drone's own report of meeting the car."""
    met = [r for r in log.drone_results if r.command == "land_on_car" and r.outcome in (
        "completed", "failed")]
    if not met:
        return {"success": False, "rendezvous_error_m": None, "wait_s": None, "flight_s": None,
                "reason": "the drone never tried to meet the car"}
    r = met[-1]
    ok = r.outcome == "completed" and r.error_m is not None and r.error_m <= tolerance_m
    return {"success": ok, "rendezvous_error_m": r.error_m, "wait_s": r.wait_s,
            "flight_s": r.flight_s, "reason": r.reason}

