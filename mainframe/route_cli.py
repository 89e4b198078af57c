"""`minicity route MAP --from SEG --to SEG [--objective time|length] [--vmax V]`: the
cheapest route over the map's road graph (mainframe/routing.py), its segments, length and
free-flow time; exit 2 naming the argument if a segment is unknown or nothing leads there."""

from __future__ import annotations

import argparse
import sys

from mainframe.mapfile import load_map
from mainframe.routing import route
from minicity.arguments import Real, text
from minicity.errors import InputError


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("map", metavar="MAP", help="shipped map name or YAML file")
    parser.add_argument("--from", dest="source", type=text, required=True,
                        help="the segment it starts on")
    parser.add_argument("--to", dest="target", type=text, required=True,
                        help="the segment it ends on")
    parser.add_argument("--objective", choices=["time", "length"], default="time",
                        help="time: free flow at vmax or a segment's lower limit (default)")
    parser.add_argument("--vmax", type=Real(0.01, 5.0), default=0.5,
                        help="free-flow speed where no lower limit holds [m/s] (default 0.5)")


def run(args: argparse.Namespace) -> int:
    road = load_map(args.map)
    for flag, sid in (("--from", args.source), ("--to", args.target)):
        if sid not in road.segments:
            raise InputError(flag, "", f"no segment {sid!r} in map {road.name}")
    found = route(road, args.source, args.target, args.objective, args.vmax)
    if found is None:
        raise InputError("--to", "", f"no route from {args.source!r} leads to {args.target!r} "
                         f"in map {road.name}")
    sys.stdout.write(f"route {args.source} -> {args.target} ({args.objective}): "
                     f"{len(found.segments)} segments, {found.length:.3f} m, "
                     f"{found.free_time_s:.2f} s at free flow\n  "
                     + " ".join(found.segments) + "\n")
    return 0
