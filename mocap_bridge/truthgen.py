"""Stand-in ground truth: bodies on circles published as `truth/{body}`, like car emulators.

For tests, benchmarks and demos of the bridge without the car emulators. Body i drives a
circle of `radius` around (2 i, 0) at `speed`, starting at phase i; with `--static` every body
stands still at its circle's start. Each TruthPose is exactly the trajectory at its header's
stamp, so a consumer can compare any mocap pose with the truth at its capture time
(`circle_pose`).

    python -m mocap_bridge.truthgen --bodies 4 --rate 200 --duration 10
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

from minicity.arguments import Integer, Real
from minicity.config import add_link_args, link_config
from minicity.link import Link
from minicity.shell import setup_logging, stop_event
from schemas.keys import TRUTH
from schemas.vehicle import TruthPose


def circle_pose(
    index: int, t_s: float, radius: float = 0.5, speed: float = 0.5
) -> tuple[float, float, float, float]:
    """(x, y, yaw, v) of body `index` at Unix time `t_s` [s]: a circle driven counter-clockwise."""
    cx = 2.0 * index
    if speed == 0.0:
        return cx + radius, 0.0, math.pi / 2, 0.0
    theta = (speed / radius) * t_s + index
    x = cx + radius * math.cos(theta)
    y = radius * math.sin(theta)
    return x, y, math.atan2(math.cos(theta), -math.sin(theta)), speed


def body_name(prefix: str, index: int) -> str:
    return f"{prefix}{index}"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--bodies", type=Integer(1, 10_000), default=4, help="how many bodies")
    parser.add_argument("--first", type=Integer(0), default=0, help="index of the first body")
    parser.add_argument("--name", default="car", help="body names: NAME0, NAME1, …")
    parser.add_argument("--rate", type=Real(above=0, hi=10_000), default=200.0,
                        help="truth messages/s per body")
    parser.add_argument("--radius", type=Real(above=0, hi=1000), default=0.5, help="[m]")
    parser.add_argument("--speed", type=Real(0, 100), default=0.5, help="[m/s]")
    parser.add_argument("--static", action="store_true", help="bodies stand still")
    parser.add_argument("--duration", type=Real(above=0), default=10.0, help="[s] then exit")
    parser.add_argument("--id", default="truthgen", help="process id on the link")
    add_link_args(parser)


def run(args: argparse.Namespace) -> int:
    setup_logging()
    stop = stop_event()
    speed = 0.0 if args.static else args.speed
    indices = range(args.first, args.first + args.bodies)
    with Link(link_config(args), "truthgen", args.id) as link:
        pubs = [(i, link.publisher(TRUTH, body=body_name(args.name, i))) for i in indices]
        link.ready()
        print(json.dumps({"ready": link.node, "bodies": args.bodies}), flush=True)
        period = 1.0 / args.rate
        start = time.monotonic()
        end = start + args.duration
        sent = 0
        tick = 0
        while not stop.is_set():
            due = start + tick * period
            now = time.monotonic()
            if now >= end:
                break
            if due > now:
                time.sleep(due - now)
            tick += 1
            for i, pub in pubs:
                header = pub.header()
                x, y, yaw, v = circle_pose(i, header.stamp_ns * 1e-9, args.radius, speed)
                pub.put(TruthPose(header, body_name(args.name, i), x, y, yaw, v))
                sent += 1
        print(json.dumps({"sent": sent}), flush=True)
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m mocap_bridge.truthgen", description=__doc__)
    configure(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
