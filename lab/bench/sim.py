"""`minicity bench sim --cars 50 --drones 10 [--humans 2] --json`: the lab's full size in sim.

The generated city of `bench fleet`, run in `--mode sim`: every process's shell in this one
process on the virtual clock, for `--seconds` of simulated time; or with `--scenario NAME
[--variant V]` a shipped scenario as it is (`--scenario city`: 50 cars through 12 zones).
Keys (contract):
- `sim_s`: simulated seconds (the processes' start to the run's end); `wall_s`: what they
  took; `realtime_factor` = sim_s / wall_s;
- `cpu_s_per_car_s`: CPU seconds per car per simulated second, this process's and its MCAP
  writer's (which runs beside it, on another core);
- `collisions`: from the run's log, as results.json counts them;
- `deadline_hit`: the agents' control periods on time (virtual time), over every car;
- `cars`, `drones`, `humans`: what ran;
- `per_car_s`: what a car-second of simulated time took in calls, messages, frames and steps
  (`bench floor` prices them).
"""

from __future__ import annotations

import argparse
import os
import resource
import tempfile
import time
from pathlib import Path
from typing import Any

from lab.bench import emit
from lab.bench.fleet import city
from lab.runner import run_sim
from mainframe.results import compute, read_log
from mainframe.scenario import Scenario, load_scenario
from minicity.arguments import Integer, Real, out_dir
from minicity.errors import InputError
from vehicle_agent.agent_cli import AgentShell
from vehicle_agent.emulator_cli import EmulatorShell


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--cars", type=Integer(1, 200), default=50)
    parser.add_argument("--drones", type=Integer(0, 250), default=10)
    parser.add_argument("--humans", type=Integer(0, 200), default=0,
                        help="of the cars, this many driven by scripted humans")
    parser.add_argument("--seconds", type=Real(1, 3600), default=60.0, help="the run's duration")
    parser.add_argument("--scenario", help="a scenario (name or file) instead of the generated "
                        "fleet; --cars, --drones, --humans, --seconds are then its own")
    parser.add_argument("--variant", help="with --scenario: one of its variants")
    parser.add_argument("--out", type=out_dir,
                        help="keep the run here (default: a temporary directory)")


def check(args: argparse.Namespace) -> None:
    if args.variant and not args.scenario:
        raise InputError("--variant", "", "needs --scenario")
    if args.humans > args.cars:
        raise InputError("--humans", "", f"must be within 0–{args.cars}, got {args.humans}")


def run(args: argparse.Namespace) -> int:
    check(args)
    scenario = load_scenario(args.scenario, args.variant) if args.scenario else None
    emit({"bench": "sim", **measure(args.cars, args.drones, args.humans, args.seconds, args.out,
                                    scenario, args.variant)})
    return 0


def _cpu() -> float:
    """[s] CPU of this process and of its finished children (the run's MCAP writer)."""
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + kids.ru_utime + kids.ru_stime


def measure(cars: int, drones: int, humans: int, seconds: float,
            keep: str | None = None, scenario: Scenario | None = None,
            variant: str | None = None) -> dict[str, Any]:
    """One run in sim of the generated city (or of `scenario`): the keys above, and what a
    car-second took (`per_car_s`: the clock's calls, recorded messages, CAN frames, physics
    steps)."""
    if scenario is not None:
        spec = scenario.spec
        cars, drones = len(spec.vehicles), len(spec.drones)
        humans = sum(v.human for v in spec.vehicles)
    with tempfile.TemporaryDirectory(prefix="minicity-sim-") as tmp:
        out = Path(keep or tmp)
        out.mkdir(parents=True, exist_ok=True)
        if scenario is None:
            scenario = load_scenario(str(city(cars, drones, seconds, out, humans=humans)))
        mcap = out / "run.mcap"
        wall, cpu = time.perf_counter(), _cpu()
        (sim,) = run_sim(scenario, [1], out, mcap, variant, f"sim{os.getpid()}")
        wall, cpu = time.perf_counter() - wall, _cpu() - cpu
        a, b = sim.window
        res = compute(scenario, read_log(mcap, f"sim{os.getpid()}", a, b), "sim", 1)
    shells = [shell for started in sim.started.values() if isinstance(started, list)
              for shell in started]
    agents = [s for s in shells if isinstance(s, AgentShell)]
    steps = sum(s.steps for s in agents)
    sim_s = (b - a) / 1e9
    car_s = cars * (sim.clock.now_ns() - sim.boot_ns) / 1e9  # the whole run, boot included
    return {
        "cars": cars,
        "drones": drones,
        "humans": humans,
        "sim_s": round(sim_s, 2),
        "wall_s": round(wall, 2),
        "realtime_factor": round(sim_s / wall, 2),
        "cpu_s": round(cpu, 2),
        "cpu_s_per_car_s": round(cpu / (cars * sim_s), 5),
        "collisions": res["summary"]["collisions"],
        "completed": res["summary"]["completed"],
        "deadline_hit": round(sum(s.on_time for s in agents) / steps, 4) if steps else 0.0,
        "messages_recorded": res["summary"]["messages_recorded"],
        "per_car_s": {
            "clock_calls": round(sim.clock.calls / car_s, 1),
            "messages_recorded": round(res["summary"]["messages_recorded"] / car_s, 1),
            "can_frames": round(sum(s.can_rx + s.can_tx for s in agents) / car_s, 1),
            "physics_steps": round(sum(s.car.steps for s in shells
                                       if isinstance(s, EmulatorShell)) / car_s, 1),
        },
    }
