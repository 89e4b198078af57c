"""`minicity bench NAME`: benchmarks that print one JSON object on stdout.

Speed targets are met here, never in timed tests. Each benchmark module defines
`configure(parser)` and `run(args) -> int`, and prints its result with `emit`; every benchmark
takes `--json`.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Iterable
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # `minicity` builds its parser from this module: keep it light
    import psutil

# name → (module, one-line help); `lab.cli` nests these under `minicity bench`.
COMMANDS: dict[str, tuple[str, str]] = {
    "link": ("lab.bench.link", "one-way latency between two processes"),
    "record": ("lab.bench.record", "recorder throughput and completeness"),
    "faults": ("lab.bench.faults", "per-message overhead of the fault layer"),
    "planner": ("lab.bench.planner", "planner compute time against scipy and lab search"),
    "e2e": ("lab.bench.e2e", "pose capture to motor command, N cars as processes"),
    "mocap": ("lab.bench.mocap", "mocap bridge latency, rate and CPU with 60 bodies"),
    "aerial": ("lab.bench.aerial", "Zenoh command → MAVLink setpoint latency, N drones"),
    "fleet": ("lab.bench.fleet", "50 cars + 10 drones in real time: deadlines, mocap, log"),
    "sim": ("lab.bench.sim", "the lab's full size in sim: real-time factor, CPU per car"),
    "floor": ("lab.bench.floor", "the least a simulated car-second costs, beside the budget"),
    "host": ("lab.bench.host", "what this machine charges for waking a process"),
}


def configure_each(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print JSON (the only output; kept "
                        "so scripts can say what they expect)")


def emit(result: dict[str, Any]) -> None:
    """Print a benchmark's result as one JSON object (the `--json` flag is accepted, always on)."""
    sys.stdout.write(json.dumps(result, indent=2) + "\n")
    sys.stdout.flush()


def cpu_seconds(procs: Iterable[psutil.Process]) -> float:
    """[s] user + system CPU time of `procs` so far (one that has exited counts 0)."""
    import psutil

    total = 0.0
    for p in procs:
        try:
            t = p.cpu_times()
            total += t.user + t.system
        except psutil.NoSuchProcess:
            pass
    return total
