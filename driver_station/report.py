"""`minicity session report FILE.mcap`: a driving session's summary, printed, and its plot
written next to the file (FILE.png): the speed profile with the commanded speed, stops and
control-zone passes; the gap to the nearest car with the near-miss threshold; the track on
the map, coloured by speed."""

from __future__ import annotations

import argparse
import json
import logging
from bisect import bisect_right
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from driver_station.sessionlog import read_session  # noqa: E402
from driver_station.summary import (  # noqa: E402
    CLOSE_GAP,
    NEAR_MISS_GAP,
    Series,
    format_summary,
    summarize,
)
from mainframe.mapfile import load_map  # noqa: E402
from mainframe.roadmap import RoadMap  # noqa: E402
from minicity.arguments import in_file, out_file
from minicity.errors import InputError  # noqa: E402

log = logging.getLogger("minicity.session")
COLORS = plt.rcParams["axes.prop_cycle"].by_key()["color"]


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", type=in_file, metavar="FILE.mcap",
                        help="a session written by minicity drive")
    parser.add_argument("--map", help="map name or file (default: the one the session names)")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    parser.add_argument("--plot", type=out_file, metavar="FILE.png", help="where to write the plot "
                        "(default: next to the session, FILE.png)")
    parser.add_argument("--no-plot", action="store_true")


def run(args: argparse.Namespace) -> int:
    path = Path(args.file)
    if not path.is_file():
        raise InputError(args.file, "", "no such file")
    try:
        data = read_session(path)
    except ValueError as exc:
        raise InputError(args.file, "", str(exc)) from None
    road, note = _road(args.map, data.meta.get("map", ""))
    summary, series = summarize(data, road)
    if note:
        summary["note"] = note
    if not args.no_plot:
        out = Path(args.plot) if args.plot else path.with_suffix(".png")
        plot(summary, series, road, out)
        summary["plot"] = str(out)
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(format_summary(summary))
        if note:
            print(note)
        if "plot" in summary:
            print(f"wrote {summary['plot']}")
    return 0


def _road(given: str | None, recorded: str) -> tuple[RoadMap | None, str]:
    """The map to measure zones on: the one asked for (errors are the user's), else the one
    the session recorded (a session outlives its map file: then no zones, and a note)."""
    if given:
        return load_map(given), ""
    if not recorded:
        return None, "the session names no map: control zones not measured (give --map)"
    try:
        return load_map(recorded), ""
    except InputError as exc:
        return None, f"map {exc}: control zones not measured (give --map)"


def plot(summary: dict[str, Any], s: Series, road: RoadMap | None, out: Path) -> Path:
    fig = plt.figure(figsize=(12, 6))
    grid = fig.add_gridspec(2, 2, width_ratios=(1.6, 1.0))
    ax_v = fig.add_subplot(grid[0, 0])
    ax_g = fig.add_subplot(grid[1, 0], sharex=ax_v)
    ax_m = fig.add_subplot(grid[:, 1])
    for i, (zone, spans) in enumerate(sorted(s.zones.items())):
        for k, (a, b) in enumerate(spans):
            for ax in (ax_v, ax_g):
                ax.axvspan(a, b, color=COLORS[(i + 2) % len(COLORS)], alpha=0.15,
                           label=f"zone {zone}" if k == 0 and ax is ax_v else None)
    if s.commanded:
        ax_v.step([t for t, _ in s.commanded], [v for _, v in s.commanded], where="post",
                  color="grey", lw=0.8, ls="--", label="commanded")
    ax_v.plot([t for t, _ in s.speed], [v for _, v in s.speed], color=COLORS[0], lw=1.3,
              label="speed")
    if s.stops:
        ax_v.plot(s.stops, [0.0] * len(s.stops), "v", color="tab:red", ms=6, label="stop")
    ax_v.set_ylabel("speed [m/s]")
    ax_v.legend(loc="upper right", fontsize=7)
    ax_v.grid(alpha=0.3)
    if s.gap:
        ax_g.plot([t for t, _ in s.gap], [g for _, g in s.gap], color=COLORS[1], lw=1.2,
                  label="gap to nearest car")
        ax_g.axhline(NEAR_MISS_GAP, color="k", lw=0.8, ls=":", label="near-miss gap (closing)")
        ax_g.axhline(CLOSE_GAP, color="tab:red", lw=0.8, ls=":", label="near miss")
        for t in s.near_misses:
            ax_g.axvline(t, color="tab:orange", lw=1.0)
        for t in s.collisions:
            ax_g.axvline(t, color="tab:red", lw=1.5)
        ax_g.set_ylim(bottom=0.0)
        ax_g.legend(loc="upper right", fontsize=7)
    else:
        ax_g.text(0.5, 0.5, "no other car within 2 m", transform=ax_g.transAxes,
                  ha="center", va="center", color="grey")
    ax_g.set_ylabel("gap [m]")
    ax_g.set_xlabel("time since the session started [s]")
    ax_g.grid(alpha=0.3)
    if road is not None:
        for path in road.paths.values():
            n = max(2, int(path.length / 0.02))
            pts = [path.pose(path.length * i / (n - 1)) for i in range(n)]
            ax_m.plot([p.x for p in pts], [p.y for p in pts], color="0.8", lw=4, zorder=1)
        for zone in road.zones.values():
            for zp in zone.paths.values():
                path = road.paths[zp.path]
                n = max(2, int(zp.length / 0.02))
                pts = [path.pose(zp.entry_s + zp.length * i / (n - 1)) for i in range(n)]
                ax_m.plot([p.x for p in pts], [p.y for p in pts], color="tab:blue", lw=1.5,
                          alpha=0.4, zorder=2)
    if s.track:
        speeds = _speed_at_track(s)
        sc = ax_m.scatter([x for _, x, _ in s.track], [y for *_, y in s.track], c=speeds, s=3,
                          cmap="viridis", zorder=3, vmin=0.0)
        fig.colorbar(sc, ax=ax_m, label="speed [m/s]", shrink=0.7)
    ax_m.set_aspect("equal")
    ax_m.set_xlabel("x [m]")
    ax_m.set_ylabel("y [m]")
    ax_m.set_title("track (zones in blue)", fontsize=9)
    fig.suptitle(f"session: car {summary['car']}, driver {summary['driver'] or '-'}, "
                 f"{summary['duration_s']:.0f} s, {summary['distance_m']:.1f} m, "
                 f"min gap {_fmt(summary['min_gap_m'])} m, near misses "
                 f"{summary['near_misses']}")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def _fmt(x: float | None) -> str:
    return "-" if x is None else f"{x:.3f}"


def _speed_at_track(s: Series) -> list[float]:
    """The latest speed sample at each track point's time."""
    if not s.speed:
        return [0.0] * len(s.track)
    times = [t for t, _ in s.speed]
    return [s.speed[max(0, bisect_right(times, t) - 1)][1] for t, _, _ in s.track]
