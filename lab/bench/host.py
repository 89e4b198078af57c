"""`minicity bench host --json`: what this machine charges for waking a process.

Every process of the stack runs on a clock or is woken by a message, so the price of one
wake-up, paid hundreds of times a second by every process, sets what a car costs. Each figure
is measured in a child process of its own, so this process's threads stay out of it:

- `sleep_overshoot_ms`: p50/p90/p99 of how late `time.sleep(5 ms)` returns;
- `wake_cpu_us`: the CPU time (user + system) a loop that sleeps to a steady grid spends per
  wake-up, at 50, 100, 200 and 400 wake-ups a second;
- `wake_cpu_us_kept_awake`: the same at 100 Hz while a second process sleeps at 2 kHz on the
  same CPU, so that the CPU seldom idles (only where CPU affinity can be set);
- `pingpong_us`: two processes bouncing a byte through pipes, on one CPU and across two:
  `round_trip` (wall time) and `cpu` (the CPU time one side spends per round trip);
- `cpuidle_driver`, `hypervisor`: what the kernel says of the machine.

On a bare-metal lab machine a wake-up costs a few microseconds. On a virtual machine whose idle
CPUs halt (cpuidle `haltpoll` with no polling) it can cost tens: docs/performance.md.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from lab.bench import emit
from minicity.arguments import Integer, Real
from minicity.stats import percentile

RATES_HZ = (50, 100, 200, 400)
_COMPANION_HZ = 2000.0


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seconds", type=Real(above=0, hi=3600), default=3.0,
                        help="[s] per sleeping loop")
    parser.add_argument("--round-trips", type=Integer(1), default=20_000, help="per ping-pong")


def run(args: argparse.Namespace) -> int:
    cpus = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
    result: dict[str, Any] = {"bench": "host", "cpus": os.cpu_count()}
    over = sorted(_child("overshoot", 400))
    result["sleep_overshoot_ms"] = {f"p{q}": round(percentile(over, q / 100), 3)
                                    for q in (50, 90, 99)}
    result["wake_cpu_us"] = {str(hz): _child("loop", hz, args.seconds, -1, 0)
                             for hz in RATES_HZ}
    if cpus:
        result["wake_cpu_us_kept_awake"] = _child("loop", 100, args.seconds, cpus[0], 1)
    pp: dict[str, Any] = {}
    if cpus:
        pp["same_cpu"] = _child("pingpong", args.round_trips, cpus[0], cpus[0])
    if len(cpus) >= 2:
        pp["across_cpus"] = _child("pingpong", args.round_trips, cpus[0], cpus[1])
    result["pingpong_us"] = pp
    result["cpuidle_driver"] = _read("/sys/devices/system/cpu/cpuidle/current_driver")
    result["hypervisor"] = " hypervisor" in _read("/proc/cpuinfo")
    emit(result)
    return 0


def _read(path: str) -> str:
    try:
        return Path(path).read_text().strip()
    except OSError:
        return ""


def _child(kind: str, *argv: float) -> Any:
    """Run one measurement in a fresh interpreter; its one line of JSON."""
    out = subprocess.run(
        [sys.executable, "-c", "from lab.bench.host import child; child()", kind,
         *map(str, argv)],
        capture_output=True, text=True, check=True, timeout=120,
    )
    return json.loads(out.stdout)


def _cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def _sleep_until(t: float) -> None:
    while (wait := t - time.monotonic()) > 0:
        time.sleep(wait)


def _loop(hz: float, seconds: float) -> float:
    """[µs] CPU per wake-up of a loop sleeping to a grid of 1/hz."""
    n = max(1, round(hz * seconds))
    c0, t = _cpu_s(), time.monotonic()
    for _ in range(n):
        t += 1.0 / hz
        _sleep_until(t)
    return round((_cpu_s() - c0) / n * 1e6, 1)


def _pingpong(n: int, mine: int, theirs: int) -> dict[str, float]:
    """A byte there and back `n` times between this process (on CPU `mine`) and a fork."""
    to_them, from_me = os.pipe()
    to_me, from_them = os.pipe()
    pid = os.fork()
    if pid == 0:  # the other side: echo until the pipe closes
        os.close(from_me)
        os.close(to_me)
        os.sched_setaffinity(0, {theirs})
        while os.read(to_them, 1):
            os.write(from_them, b"y")
        os._exit(0)
    os.close(to_them)
    os.close(from_them)
    os.sched_setaffinity(0, {mine})
    os.write(from_me, b"x")  # one round to settle both sides on their CPUs
    os.read(to_me, 1)
    c0, w0 = _cpu_s(), time.perf_counter()
    for _ in range(n):
        os.write(from_me, b"x")
        os.read(to_me, 1)
    wall, cpu = time.perf_counter() - w0, _cpu_s() - c0
    os.close(from_me)
    os.waitpid(pid, 0)
    os.close(to_me)
    return {"round_trip": round(wall / n * 1e6, 1), "cpu": round(cpu / n * 1e6, 1)}


def child() -> None:
    """Entry point of a measuring child: `KIND ARGS…` on argv, one line of JSON on stdout."""
    kind, argv = sys.argv[1], [float(a) for a in sys.argv[2:]]
    out: Any
    if kind == "overshoot":
        out = []
        for _ in range(int(argv[0])):
            t = time.monotonic()
            time.sleep(0.005)
            out.append((time.monotonic() - t - 0.005) * 1e3)
    elif kind == "loop":
        hz, seconds, cpu, companion = argv[0], argv[1], int(argv[2]), bool(argv[3])
        other = None
        if cpu >= 0:
            os.sched_setaffinity(0, {cpu})
        if companion:
            other = subprocess.Popen([
                sys.executable, "-c",
                f"import os, time; os.sched_setaffinity(0, {{{cpu}}})\n"
                f"end = time.monotonic() + {seconds + 5.0}\n"  # ends even if orphaned
                f"while time.monotonic() < end: time.sleep({1.0 / _COMPANION_HZ})"])
            time.sleep(0.3)
        try:
            out = _loop(hz, seconds)
        finally:
            if other is not None:
                other.kill()
                other.wait()
    elif kind == "pingpong":
        out = _pingpong(int(argv[0]), int(argv[1]), int(argv[2]))
    else:
        raise SystemExit(f"bench host: no measurement {kind!r}")
    print(json.dumps(out))
