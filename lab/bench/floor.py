"""`minicity bench floor --json`: the least a simulated car-second can cost in this Python.

A car-second of the lab's traffic is so many clock calls, messages, CAN frames and physics
steps (counted in a short `bench sim` run of the generated city). Each of those needs at
least one library or physics call: a message a JSON encode and decode and an MCAP write, a
frame a python-can message with its DBC packing and a decode, a step the motor's and the
body's integration, a call a heap push and pop. Timed alone, in a tight loop, and multiplied
by the counts, they give the floor: what a car-second costs if every line of our own logic
(tracking, planning, the camera model, fault rules, the safety checks) were free. Beside it:
what the run measured, and the budget a real-time factor of `--factor` at `--fleet` cars
leaves (one core).
"""

from __future__ import annotations

import argparse
import heapq
import io
import random
import timeit
from collections.abc import Callable
from typing import Any

from mcap.writer import CompressionType, Writer

from lab.bench import emit
from lab.bench.sim import measure
from minicity.arguments import Integer, Real
from schemas import canframes as cf
from schemas import codec
from schemas.header import Header
from schemas.vehicle import MocapPose
from vehicle_agent.body import Body
from vehicle_agent.motor import Motor


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--cars", type=Integer(1, 50), default=5, help="the counting run's cars")
    parser.add_argument("--seconds", type=Real(5, 600), default=15.0,
                        help="the counting run's duration")
    parser.add_argument("--fleet", type=Integer(1), default=50,
                        help="the budget's fleet size")
    parser.add_argument("--factor", type=Real(above=0, hi=1000), default=3.0,
                        help="the budget's real-time factor")


def _us(fn: Callable[[], Any], n: int = 20_000) -> float:
    """[µs] one call of `fn`, the best of five loops (the floor: the least it takes here)."""
    return min(timeit.repeat(fn, number=n, repeat=5)) / n * 1e6


def costs() -> dict[str, float]:
    """[µs] the calls each counted thing needs, at the least."""
    pose = MocapPose(Header("mocap", 1, 1), "car1", 1, 1, 1.0, 2.0, 0.0, 0.0, 0.0, 0.1, 0.99)
    decoder = codec.decoder(MocapPose)
    payload = codec.encode(pose)
    writer = Writer(io.BytesIO(), compression=CompressionType.ZSTD)
    writer.start()
    channel = writer.register_channel("k", "json", 0)
    t = iter(range(1, 1 << 62))

    def message() -> None:
        decoder.decode(codec.encode(pose))
        n = next(t)
        writer.add_message(channel, n, payload, n, 0)

    frame = cf.vesc_frame("VESC_STATUS", 1, ERPM=1000, Current=1.2, Duty=0.1)

    def can_frame() -> None:
        cf.decode(cf.vesc_frame("VESC_STATUS", 1, ERPM=1000, Current=1.2, Duty=0.1))

    motor, body = Motor(), Body(rng=random.Random(1))

    def physics_step() -> None:
        motor.step(0.005, 1.0)
        body.step(0.005, 0.5, 0.1)

    heap: list[tuple[int, int, None]] = []

    def clock_call() -> None:
        heapq.heappush(heap, (1, 2, None))
        heapq.heappop(heap)

    cf.decode(frame)  # the DBC's tables built before the timing
    return {"clock_calls": _us(clock_call), "messages_recorded": _us(message),
            "can_frames": _us(can_frame), "physics_steps": _us(physics_step)}


def run(args: argparse.Namespace) -> int:
    ran = measure(args.cars, max(1, args.cars // 5), 0, args.seconds)
    per = ran["per_car_s"]
    cost = {k: round(v, 3) for k, v in costs().items()}
    floor = {k: per[k] * cost[k] / 1000 for k in per}  # from the figures printed
    emit({
        "bench": "floor",
        "cars": args.cars,
        "per_car_s": per,
        "cost_us": cost,
        "floor_ms_per_car_s": {**{k: round(v, 2) for k, v in floor.items()},
                               "total": round(sum(floor.values()), 2)},
        "measured_ms_per_car_s": round(ran["cpu_s_per_car_s"] * 1000, 2),
        "budget_ms_per_car_s": round(1000 / (args.factor * args.fleet), 2),
        "fleet": args.fleet,
        "factor": args.factor,
    })
    return 0
