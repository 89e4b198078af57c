"""`minicity bench fleet --cars 50 --drones 10 --json`: the lab's full size in real time.

A hil run of a generated city (one merge per six cars, a depot per drone) with everything the
lab has: every car's emulator and agent, every drone's emulator and aerial agent, the mocap
bridge at 100 Hz for every body, the mainframe coordinating the merges, the recorder, the
router — for `--seconds` of the run. `--agents-per-process K` hosts K cars' agents in one
process and their emulators in another (the default, 1, is the lab's one per process).
Keys:
- `deadline_hit`: control periods run on time, over every car's agent;
- `mocap_rate_hz_min`: the fewest mocap frames any body had in any whole second (recorded);
- `e2e_p99_ms`: pose capture → motor command on the bus, the worst car's p99;
- `recorded`, `published`: messages in run.mcap, and messages their senders' sequence
  numbers say were published over the same span (a gap is a message the log lost);
- `cpu_pct` (of one core) and `rss_mb` (peak of the sum) over every process of the run.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import tempfile
import threading
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

import msgspec
import psutil
from mcap.reader import make_reader

from lab.bench import emit
from lab.runner import RunFailedError, experiment
from mainframe.scenario import load_scenario
from minicity.arguments import Integer, Real, out_dir
from minicity.stats import percentile
from schemas.header import Header

CARS_PER_MERGE = 6


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--cars", type=Integer(1, 200), default=50)
    parser.add_argument("--drones", type=Integer(0, 250), default=10)
    parser.add_argument("--seconds", type=Real(above=0, hi=3600), default=60.0,
                        help="the run's duration")
    parser.add_argument("--agents-per-process", type=Integer(1),
                        default=1, metavar="K")
    parser.add_argument("--out", type=out_dir,
                        help="keep the run here (default: a temporary directory)")


def city(n_cars: int, n_drones: int, seconds: float, where: Path, humans: int = 0) -> Path:
    """Write the fleet's map and scenario: merges side by side, 4 m apart, six cars each
    (three on the main road, three on the ramp), drones at depots beside them; `humans` of
    the cars, the first on a main road of merge after merge, driven by scripted humans."""
    merges = math.ceil(n_cars / CARS_PER_MERGE)
    segments: dict[str, Any] = {}
    paths: dict[str, Any] = {}
    zones: dict[str, Any] = {}
    for m in range(merges):
        y = 4.0 * m
        segments |= {
            f"main_in{m}": {"start": [-7.0, y, 0], "length": 7.0},
            f"main_out{m}": {"after": f"main_in{m}", "length": 14.0},
            f"ramp_merge{m}": {"before": f"main_out{m}", "radius": 1.0, "angle": -30},
            f"ramp_in{m}": {"before": f"ramp_merge{m}", "length": 6.0},
        }
        paths |= {f"main{m}": {"segments": [f"main_in{m}", f"main_out{m}"]},
                  f"ramp{m}": {"segments": [f"ramp_in{m}", f"ramp_merge{m}", f"main_out{m}"]}}
        zones[f"merge{m}"] = {"paths": {
            f"main{m}": {"entry_before_conflict": 3.0, "exit_after_conflict": 1.0,
                         "priority": True},
            f"ramp{m}": {"entry_before_conflict": 3.0, "exit_after_conflict": 1.0,
                         "sign": "yield"}}}
    road = where / "fleet-map.yaml"
    road.write_text(json.dumps({"name": "fleet", "segments": segments, "paths": paths,
                                "zones": zones}))
    vehicles = []
    for i in range(n_cars):
        m, j = divmod(i, CARS_PER_MERGE)
        ramp = j >= CARS_PER_MERGE // 2
        vehicles.append({"id": str(i + 1), "path": f"{'ramp' if ramp else 'main'}{m}",
                         "release_s": 3.0 * (j % 3) + (0.5 if ramp else 0.0) + 0.2 * m,
                         "entry_speed": 0.3})
    main_road = [m * CARS_PER_MERGE + j for j in range(CARS_PER_MERGE // 2)
                 for m in range(merges)]  # the first car of each main road, the second, …
    for i in [i for i in main_road if i < n_cars][:humans]:
        vehicles[i]["human"] = True
    drones = [{"id": str(d + 1), "x": -9.0, "y": 4.0 * d + 1.0} for d in range(n_drones)]
    scenario = where / "fleet.yaml"
    scenario.write_text(json.dumps({
        "name": "fleet", "description": f"{n_cars} cars at {merges} merges, {n_drones} drones",
        "map": str(road), "controller": "optimal", "duration_s": seconds, "runs": 1,
        "stage_m": 1.0, "limits": {"vmin": 0.15, "vmax": 0.5, "umin": -0.45, "umax": 0.45},
        "safety": {"gamma": 0.07, "rho": 1.0}, "idm": {"v0": 0.3},
        "vehicles": vehicles, "drones": drones}))
    return scenario


class Usage(threading.Thread):
    """CPU and memory of this process's descendants, sampled every second. CPU is rated over
    the steady part (every process up: the run, not the start-up or teardown); memory is the
    largest sum of RSS (shared pages counted in each process: an upper bound) and of PSS."""

    def __init__(self) -> None:
        super().__init__(daemon=True)
        self.samples: list[tuple[float, float, int, int, int]] = []  # t, cpu s, n, rss, pss
        self.by_kind: list[dict[str, float]] = []  # per sample: process kind → cpu s
        self.done = threading.Event()
        self._kinds: dict[int, str] = {}

    def kind(self, p: psutil.Process) -> str:
        """`agent`, `emulator`, `router`, … : the minicity subcommand a process runs."""
        if p.pid not in self._kinds:
            argv = p.cmdline()
            i = argv.index("lab.cli") if "lab.cli" in argv else -1
            self._kinds[p.pid] = argv[i + 1] if 0 <= i < len(argv) - 1 else "other"
        return self._kinds[p.pid]

    def run(self) -> None:
        me = psutil.Process(os.getpid())
        while not self.done.wait(1.0):
            cpu, rss, pss, n = 0.0, 0, 0, 0
            kinds: dict[str, float] = defaultdict(float)
            for p in me.children(recursive=True):
                try:
                    t = p.cpu_times()
                    mem = p.memory_full_info()
                    kinds[self.kind(p)] += t.user + t.system
                except psutil.NoSuchProcess:
                    continue
                cpu += t.user + t.system
                rss += mem.rss
                pss += getattr(mem, "pss", mem.rss)
                n += 1
            self.samples.append((time.monotonic(), cpu, n, rss, pss))
            self.by_kind.append(dict(kinds))

    def summary(self) -> dict[str, float]:
        most = max((n for _, _, n, _, _ in self.samples), default=0)
        steady = [i for i, x in enumerate(self.samples) if x[2] == most]
        a, b = steady[0], steady[-1]
        (t0, c0, *_), (t1, c1, *_) = self.samples[a], self.samples[b]
        span = t1 - t0 or math.inf
        kinds = {k: round(100.0 * (v - self.by_kind[a].get(k, 0.0)) / span, 1)
                 for k, v in sorted(self.by_kind[b].items())}
        return {"processes": most,
                "cpu_pct": round(100.0 * (c1 - c0) / span, 1),
                "cpu_pct_by_kind": kinds,
                "steady_s": round(t1 - t0, 1),
                "rss_mb": round(max(x[3] for x in self.samples) / 2**20, 1),
                "pss_mb": round(max(x[4] for x in self.samples) / 2**20, 1)}


class _Stamped(msgspec.Struct):
    header: Header


class _Pose(msgspec.Struct):
    body: str
    capture_ns: int


def log_counts(mcap: Path) -> dict[str, Any]:
    """From run.mcap: messages recorded, messages published by sequence numbers over the
    same span (per sender and key), and each mocap body's frames per whole second. A message
    without a minicity header (a Foxglove view, a liveliness change) has no sequence number:
    it counts as published once recorded."""
    recorded = 0
    seqs: dict[tuple[str, str], list[int]] = defaultdict(lambda: [1 << 62, -1, 0])
    frames: dict[str, list[int]] = defaultdict(list)
    stamped = msgspec.json.Decoder(_Stamped)
    pose = msgspec.json.Decoder(_Pose)
    with open(mcap, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages():
            recorded += 1
            try:
                h = stamped.decode(message.data).header
            except msgspec.DecodeError:
                continue
            s = seqs[(channel.topic, h.source)]
            s[0], s[1], s[2] = min(s[0], h.seq), max(s[1], h.seq), s[2] + 1
            if "/mocap/" in channel.topic:
                try:
                    p = pose.decode(message.data)
                except msgspec.DecodeError:
                    continue
                frames[p.body].append(p.capture_ns)
    published = sum(hi - lo + 1 for lo, hi, _ in seqs.values())
    in_order = sum(n for _, _, n in seqs.values())
    rates = []
    for stamps in frames.values():
        per_s: dict[int, int] = defaultdict(int)
        for t in stamps:
            per_s[t // 1_000_000_000] += 1
        whole = sorted(per_s)[1:-1]  # the first and last seconds are partial
        rates += [per_s[s] for s in whole]
    return {"recorded": recorded, "published": published + (recorded - in_order),
            "mocap_rate_hz_min": min(rates) if rates else 0, "bodies": len(frames)}


def agent_summaries(logs: Path) -> list[dict[str, Any]]:
    out = []
    for f in sorted(logs.glob("run1/agent*.out")):
        out += [json.loads(line) for line in f.read_text().splitlines() if line.startswith("{")]
    return out


def run(args: argparse.Namespace) -> int:
    k = args.agents_per_process
    with tempfile.TemporaryDirectory(prefix="minicity-fleet-") as tmp:
        out = Path(args.out or tmp)
        out.mkdir(parents=True, exist_ok=True)
        scenario = load_scenario(str(city(args.cars, args.drones, args.seconds, out)))
        usage = Usage()
        usage.start()
        try:
            report = experiment(scenario, [1], out, "hil", prefix=f"fleet{os.getpid()}",
                                plots=False, keep_going=True, per_process=k)
        except RunFailedError as exc:  # e.g. the fleet never came up: say so, as JSON
            usage.done.set()
            emit({"bench": "fleet", "cars": args.cars, "drones": args.drones,
                  "agents_per_process": k, "error": str(exc).splitlines()[0][:300]})
            return 1
        usage.done.set()
        usage.join()
        agents = agent_summaries(out / "logs")
        counts = log_counts(out / "run.mcap")
    use = usage.summary()
    steps = sum(a["steps"] for a in agents)
    p99s = sorted(a["e2e_p99_ms"] for a in agents)
    s = report["summary"]
    emit({
        "bench": "fleet",
        "cars": args.cars,
        "drones": args.drones,
        "agents_per_process": k,
        "seconds": args.seconds,
        "deadline_hit": round(sum(a["deadline_hit"] * a["steps"] for a in agents) / steps, 4)
        if steps else 0.0,
        "mocap_rate_hz_min": counts["mocap_rate_hz_min"],
        "e2e_p99_ms": round(p99s[-1], 2) if p99s else None,
        "e2e_p99_ms_median_car": round(percentile(p99s, 0.5), 2) if p99s else None,
        "e2e_p50_ms_median_car": round(percentile(sorted(a["e2e_p50_ms"] for a in agents),
                                                  0.5), 2) if agents else None,
        "recorded": counts["recorded"],
        "published": counts["published"],
        **use,
        "agents_reporting": len(agents),
        "collisions": s["collisions"],
        "completed": s["completed"],
        "stopped": report.get("stopped", []),
    })
    return 0
