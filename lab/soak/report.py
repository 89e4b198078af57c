"""soak.json from a soak's log and what its watchers saw: what each fault did, whether the
cars came back from it, what was lost, how memory and planning went over the hours.

Read from the log in one pass, part by part:
- a car is in a safety stop while its status names a fault (`pose_stale`,
  `reference_stale`, `mainframe_lost`, `can_status_stale`, `aeb`) or its mode is `estop` or
  `fault` (a planned stop before a zone entry is neither);
- recorded against published: every message's header names its sender and its place in that
  sender's stream (`seq`, per key), so a gap in a stream is a message published and not
  recorded; a gap that spans the time between two parts of the log (the recorder down) is
  counted apart from one while it was up;
- plans and their compute time, zone exits (traffic that got through), from the mainframe's
  zone events.
"""

from __future__ import annotations

import math
import statistics
from bisect import bisect_left
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import msgspec

from lab.soak.plan import LinkPhase, SoakPlan
from mainframe.scenario import ProcessFault
from minicity import runlog
from schemas import codec
from schemas.header import Stamped
from schemas.keys import STATUS, ZONE_EVENT, Keys
from schemas.mainframe import ZoneEvent
from schemas.vehicle import VehicleStatus

NS = 1_000_000_000
BIN_S = 30.0  # [s] the timeline's bins
RSS_SETTLE_S = 60.0  # [s] memory is judged from this long after a process started
LEASE_S = 2.0  # [s] a resumed process's session is back within this (its lease: 1 s)
RECOVER_WITHIN_S = 30.0  # [s] a fault is recovered from when every car is back within this
SAFETY_MODES = ("estop", "fault")
_stamped = msgspec.json.Decoder(Stamped)


@dataclass
class Stream:
    """One sender's messages on one key: the last recorded place, what is missing (a gap:
    [missing, from ns, to ns, lowest seq, highest seq]; filled in as late messages come —
    threads of one sender may put in another order than they numbered)."""

    seq: int = -1
    stamp_ns: int = 0
    recorded: int = 0
    gaps: list[list[int]] = field(default_factory=list)


@dataclass
class LogFacts:
    parts: list[tuple[int, int]] = field(default_factory=list)  # each part's first, last ns
    streams: dict[tuple[str, str], Stream] = field(default_factory=dict)
    # car → status samples (t ns, in a safety stop, cause)
    status: dict[str, list[tuple[int, bool, str]]] = field(
        default_factory=lambda: defaultdict(list))
    plans: list[tuple[int, float]] = field(default_factory=list)  # (t ns, compute µs)
    exits: list[int] = field(default_factory=list)
    unrecorded: int = 0  # messages without a header (Foxglove's, liveliness): not counted


def read(mcap: Path, prefix: str) -> LogFacts:
    """Everything soak.json needs from the log, one pass over each part."""
    keys = Keys(prefix)
    facts = LogFacts()
    for part in runlog.parts(mcap):
        first = last = 0
        for _, channel, message in runlog.part_messages(part):
            first = first or message.log_time
            last = message.log_time
            _count(facts, channel.topic, message.data)
            topic = keys.topic_of(channel.topic)
            try:
                if topic is STATUS:
                    st = codec.decode(message.data, VehicleStatus)
                    stopped = bool(st.faults) or st.mode in SAFETY_MODES
                    cause = st.faults[0] if st.faults else st.mode
                    facts.status[st.car].append((st.header.stamp_ns, stopped, cause))
                elif topic is ZONE_EVENT:
                    e = codec.decode(message.data, ZoneEvent)
                    if e.kind == "plan" and e.plan is not None:
                        facts.plans.append((e.t_ns, e.plan.compute_us))
                    elif e.kind == "exit":
                        facts.exits.append(e.t_ns)
            except ValueError:
                continue  # garbage in the log: not ours to score
        if first:
            facts.parts.append((first, last))
    return facts


def _count(facts: LogFacts, key: str, payload: bytes) -> None:
    try:
        header = _stamped.decode(payload).header
    except (msgspec.DecodeError, msgspec.ValidationError):
        header = None
    if header is None:
        facts.unrecorded += 1
        return
    s = facts.streams.get((key, header.source))
    if s is None:
        s = facts.streams[(key, header.source)] = Stream()
    s.recorded += 1
    seq = header.seq
    if 0 <= seq <= s.seq:
        late = next((g for g in reversed(s.gaps[-8:]) if g[3] <= seq <= g[4]), None)
        if late is not None:  # one that was put after a later one: not missing after all
            late[0] -= 1
            return
        s.seq, s.stamp_ns = seq, header.stamp_ns  # a restarted sender starts again at 0
        return
    if s.seq >= 0 and seq > s.seq + 1:
        s.gaps.append([seq - s.seq - 1, s.stamp_ns, header.stamp_ns, s.seq + 1, seq - 1])
    elif s.seq < 0 and seq > 0:  # its first messages came before the log's start
        s.gaps.append([seq, 0, header.stamp_ns, 0, seq - 1])
    s.seq, s.stamp_ns = seq, header.stamp_ns


def messages(facts: LogFacts, down: list[tuple[int, int]],
             hung: dict[str, list[tuple[int, int]]] | None = None) -> dict[str, Any]:
    """Recorded against published; a gap overlapping a window in `down` (the recorder not
    running) is counted apart, and so is one of a sender within `hung[sender]` (its own
    process stopped: a publication as it resumes, before its session is back, never reached
    the wire)."""
    lost = missed = unseen = stalled = recorded = 0
    worst: list[dict[str, Any]] = []
    for (key, source), s in facts.streams.items():
        recorded += s.recorded
        mine = (hung or {}).get(source, [])
        for n, a, b, _, _ in s.gaps:
            if n == 0:
                continue
            if a == 0:
                unseen += n
            elif any(a < hi and b > lo for lo, hi in down):
                missed += n
            elif any(a < hi and b > lo for lo, hi in mine):
                stalled += n
            else:
                lost += n
                worst.append({"key": key, "source": source, "missing": n,
                              "after_ns": a, "before_ns": b})
    worst.sort(key=lambda g: -g["missing"])
    return {"published": recorded + lost + missed + unseen + stalled, "recorded": recorded,
            "lost_while_recorder_up": lost, "missed_while_recorder_down": missed,
            "before_first_recorded": unseen, "unsent_while_sender_stopped": stalled,
            "streams": len(facts.streams), "without_header": facts.unrecorded,
            "worst_gaps": worst[:10]}


def stopped_senders(plan: SoakPlan, epoch_ns: int) -> dict[str, list[tuple[int, int]]]:
    """Per sender (node name), the windows its process was stopped (SIGSTOP), and the lease
    after it in which its session comes back."""
    out: dict[str, list[tuple[int, int]]] = defaultdict(list)
    for f in plan.process_faults:
        if f.action == "stop":
            kind, id_ = _token(f.process)
            out[f"{kind}/{id_}"].append((epoch_ns + int(f.at_s * NS),
                                         epoch_ns + int((f.at_s + f.for_s + LEASE_S) * NS)))
    return dict(out)


def recorder_down(facts: LogFacts) -> list[tuple[int, int]]:
    """Between two parts of the log: from the last message of one to the first of the next."""
    return [(a[1], b[0]) for a, b in zip(facts.parts, facts.parts[1:], strict=False)]


# --- safety stops and recovery -----------------------------------------------------------------
def stops(facts: LogFacts) -> list[tuple[str, int, int, str]]:
    """Every safety stop: (car, from, to ns, cause)."""
    out = []
    for car, samples in facts.status.items():
        start: tuple[int, str] | None = None
        for t, stopped, cause in sorted(samples):
            if stopped and start is None:
                start = (t, cause)
            elif not stopped and start is not None:
                out.append((car, start[0], t, start[1]))
                start = None
        if start is not None:
            out.append((car, start[0], samples[-1][0], start[1]))
    return sorted(out, key=lambda s: s[1])


def by_cause(episodes: list[tuple[str, int, int, str]]) -> dict[str, dict[str, float]]:
    out: dict[str, dict[str, float]] = {}
    for _, a, b, cause in episodes:
        c = out.setdefault(cause, {"count": 0, "seconds": 0.0})
        c["count"] += 1
        c["seconds"] = round(c["seconds"] + (b - a) / NS, 2)
    return dict(sorted(out.items()))


def recovered_after(facts: LogFacts, t_ns: int) -> float | None:
    """[s] from `t_ns` until every car's status is out of a safety stop (0: none was in one
    then); None if one is not within RECOVER_WITHIN_S."""
    latest = t_ns
    for samples in facts.status.values():
        ordered = sorted(samples)
        i = bisect_left(ordered, (t_ns,))
        ok = next((t for t, stopped, _ in ordered[i:] if not stopped), None)
        if ok is None or ok - t_ns > RECOVER_WITHIN_S * NS:
            return None
        if i < len(ordered) and ordered[i][1]:
            latest = max(latest, ok)
    return (latest - t_ns) / NS


def faults(facts: LogFacts, plan: SoakPlan, epoch_ns: int, acted: dict[int, int],
           presence: list[tuple[float, str, str, bool]], episodes: list[tuple[str, int, int, str]],
           end_s: float) -> list[dict[str, Any]]:
    """Per injected fault: when, what it did (a link rule: messages delayed or dropped; a
    process: its token gone and back, as the runner saw it), the safety stops it caused, and
    how long after it ended every car was out of them."""
    out = []
    for i, ph in enumerate(plan.phases):
        if ph.rules and ph.at_s < end_s:
            out.append(_link(facts, ph, i, epoch_ns, acted, episodes))
    for f in plan.process_faults:
        if f.at_s < end_s:
            out.append(_process(facts, f, epoch_ns, presence, episodes))
    return sorted(out, key=lambda f: f["at_s"])


def _caused(episodes: list[tuple[str, int, int, str]], a: int, b: int) -> dict[str, int]:
    out: dict[str, int] = defaultdict(int)
    for _, start, _, cause in episodes:
        if a <= start <= b:
            out[cause] += 1
    return dict(out)


def _link(facts: LogFacts, ph: LinkPhase, i: int, epoch_ns: int, acted: dict[int, int],
          episodes: list[tuple[str, int, int, str]]) -> dict[str, Any]:
    end = epoch_ns + int(ph.until_s * NS)
    rec = recovered_after(facts, end)
    return {"kind": "link", "what": f"{ph.link}: {ph.what}", "at_s": round(ph.at_s, 2),
            "until_s": round(ph.until_s, 2), "acted": acted.get(i),
            "stops": _caused(episodes, epoch_ns + int(ph.at_s * NS),
                             end + int((rec or 0.0) * NS)),
            "recovered_s": rec}


def _token(process: str) -> tuple[str, str]:
    """The liveliness token of a run's process by its name."""
    for kind in ("agent", "emulator", "station"):
        if process.startswith(kind):
            return kind, process.removeprefix(kind) if kind != "station" else f"st{process[7:]}"
    return {"mocap": ("mocap", "mocap"), "recorder": ("recorder", "rec"),
            "mainframe": ("mainframe", "main")}[process]


def _process(facts: LogFacts, f: ProcessFault, epoch_ns: int,
             presence: list[tuple[float, str, str, bool]],
             episodes: list[tuple[str, int, int, str]]) -> dict[str, Any]:
    kind, id_ = _token(f.process)
    mine = [(t, alive) for t, k, i, alive in presence if (k, i) == (kind, id_)]
    gone = next((t for t, alive in mine if t >= f.at_s and not alive), None)
    back = next((t for t, alive in mine if gone is not None and t > gone and alive), None)
    ended = max(f.at_s + f.for_s, back or 0.0)
    end = epoch_ns + int(ended * NS)
    rec = recovered_after(facts, end)
    return {"kind": "process", "what": f"{f.action} {f.process}"
            + (f" for {f.for_s:g} s" if f.for_s else ""), "at_s": f.at_s,
            "until_s": round(ended, 2),
            "noticed_s": None if gone is None else round(gone - f.at_s, 3),
            "back_s": None if back is None else round(back - f.at_s, 3),
            "stops": _caused(episodes, epoch_ns + int(f.at_s * NS),
                             end + int((rec or 0.0) * NS)),
            "recovered_s": rec}


# --- memory and the timeline -------------------------------------------------------------------
def memory(samples: dict[str, list[tuple[float, int, float]]]) -> dict[str, dict[str, Any]]:
    """Per process: its latest instance's RSS a minute after it started and at the end, and
    how much it grew from then (`growth_pct`) and over the second half of its life
    (`late_growth_pct`: a leak keeps growing there; a one-time step does not)."""
    out = {}
    for name, series in sorted(samples.items()):
        pid = series[-1][1]
        mine = [(t, mb) for t, p, mb in series if p == pid]
        base = next(((t, mb) for t, mb in mine if t >= mine[0][0] + RSS_SETTLE_S), None)
        end = mine[-1]
        half = next((x for x in mine if x[0] >= (mine[0][0] + end[0]) / 2.0), None)
        out[name] = {
            "start_mb": mine[0][1], "at_1min_mb": base[1] if base else None,
            "end_mb": end[1], "restarts": len({p for _, p, _ in series}) - 1,
            "growth_pct": _growth(base, end),
            "late_growth_pct": _growth(half, end) if base else None,
        }
    return out


def _growth(since: tuple[float, float] | None, end: tuple[float, float]) -> float | None:
    """[%] from the (t, MB) sample `since` to `end`."""
    if since is None or end[0] <= since[0]:
        return None
    return round(100.0 * (end[1] - since[1]) / since[1], 2)


def timeline(facts: LogFacts, epoch_ns: int, end_s: float) -> list[dict[str, Any]]:
    """Per BIN_S: plans and their compute time, zone exits, cars in a safety stop (mean)."""
    bins = max(1, math.ceil(end_s / BIN_S))
    plans: list[list[float]] = [[] for _ in range(bins)]
    exits = [0] * bins
    stopped = [[0, 0] for _ in range(bins)]

    def at(t_ns: int) -> int | None:
        k = int((t_ns - epoch_ns) / NS // BIN_S)
        return k if 0 <= k < bins else None

    for t, us in facts.plans:
        if (k := at(t)) is not None:
            plans[k].append(us)
    for t in facts.exits:
        if (k := at(t)) is not None:
            exits[k] += 1
    for samples in facts.status.values():
        for t, s, _ in samples:
            if (k := at(t)) is not None:
                stopped[k][0] += s
                stopped[k][1] += 1
    cars = len(facts.status) or 1
    return [{"t_s": k * BIN_S, "plans": len(plans[k]),
             "plan_us_median": round(statistics.median(plans[k]), 1) if plans[k] else None,
             "plan_us_max": round(max(plans[k]), 1) if plans[k] else None,
             "exits": exits[k],
             "cars_stopped": round(cars * stopped[k][0] / stopped[k][1], 2)
             if stopped[k][1] else 0.0} for k in range(bins)]


def plans(facts: LogFacts) -> dict[str, Any]:
    us = sorted(u for _, u in facts.plans)
    if not us:
        return {"count": 0, "plan_us_median": None, "plan_us_p99": None, "plan_us_max": None}
    return {"count": len(us), "plan_us_median": round(statistics.median(us), 1),
            "plan_us_p99": round(us[min(len(us) - 1, int(0.99 * len(us)))], 1),
            "plan_us_max": round(us[-1], 1)}
