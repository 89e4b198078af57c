"""`minicity route MAP --from SEG --to SEG [--objective time|energy|length] [--vmax V]
[--delays RESULTS.json]`: the cheapest route over the map's road graph (mainframe/routing.py),
its segments, length, predicted time and energy and the zones it enters; `--delays` takes
each zone's current delay from a run's results (`zones[].mean_delay_s`). Exit 2 naming the
argument if a segment is unknown, nothing leads there, or the results do not read."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import msgspec

from mainframe.mapfile import load_map
from mainframe.routing import route
from minicity.arguments import Real, in_file, text
from minicity.errors import InputError


class _Zone(msgspec.Struct):
    zone: str
    mean_delay_s: float | None = None


class _Results(msgspec.Struct):
    zones: list[_Zone] = []


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("map", metavar="MAP", help="shipped map name or YAML file")
    parser.add_argument("--from", dest="source", type=text, required=True,
                        help="the segment it starts on")
    parser.add_argument("--to", dest="target", type=text, required=True,
                        help="the segment it ends on")
    parser.add_argument("--objective", choices=["time", "energy", "length"], default="time",
                        help="time: the predicted travel time (default); energy: eco-routing, "
                        "the least predicted ½∫u² (speed changes, absorbing zone delays)")
    parser.add_argument("--vmax", type=Real(0.01, 5.0), default=0.5,
                        help="free-flow speed where no lower limit holds [m/s] (default 0.5)")
    parser.add_argument("--delays", type=in_file, metavar="RESULTS.json",
                        help="each zone's current delay: a run's results.json (default: none)")


def delays_from(path: str) -> dict[str, float]:
    """zone → mean delay [s] from a run's results; one line naming the file if it won't do."""
    try:
        got = msgspec.json.decode(Path(path).read_bytes(), type=_Results)
    except (OSError, msgspec.DecodeError, msgspec.ValidationError) as exc:
        raise InputError(path, "zones", f"not a run's results: {exc}") from None
    out = {}
    for k, z in enumerate(got.zones):
        d = z.mean_delay_s
        if d is not None and not (math.isfinite(d) and d >= 0.0):
            raise InputError(path, f"zones[{k}].mean_delay_s", f"{d} is not a delay")
        out[z.zone] = d or 0.0
    return out


def run(args: argparse.Namespace) -> int:
    road = load_map(args.map)
    for flag, sid in (("--from", args.source), ("--to", args.target)):
        if sid not in road.segments:
            raise InputError(flag, "", f"no segment {sid!r} in map {road.name}")
    delays = delays_from(args.delays) if args.delays else {}
    found = route(road, args.source, args.target, args.objective, args.vmax, delays)
    if found is None:
        raise InputError("--to", "", f"no route from {args.source!r} leads to {args.target!r} "
                         f"in map {road.name}")
    p = found.predicted
    sys.stdout.write(f"route {args.source} -> {args.target} ({args.objective}): "
                     f"{len(found.segments)} segments, {found.length:.3f} m, "
                     f"{found.free_time_s:.2f} s at free flow\n"
                     f"  predicted: {p.time_s:.2f} s, energy {p.energy:.5f} m²/s³, zones "
                     f"{' '.join(p.zones) or 'none'}\n  "
                     + " ".join(found.segments) + "\n")
    return 0
