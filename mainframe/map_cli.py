"""`minicity map check MAP`, `minicity map show MAP --out map.png` and `minicity map export MAP
--format opendrive --out map.xodr`.

MAP is a shipped map's name (roundabout, intersection, merge, corridor, speed_reduction, …) or
a YAML file. `check` prints what the geometry resolves to (paths, their speed limits, zones and
their kinds, conflict points with zone-local s on each path, near misses) so an author can
verify a file; `show` draws it; `export` writes it for
other tools (`mainframe/opendrive.py`).
"""

from __future__ import annotations

import argparse
import math
import pathlib
import sys
from collections import Counter, defaultdict
from datetime import date
from typing import Any

from mainframe.conflicts import CLEARANCE, near_misses, unzoned
from mainframe.mapfile import check_speed_limits, load_map
from mainframe.opendrive import to_xodr
from mainframe.roadmap import Path, RoadMap
from mainframe.routing import successors
from mainframe.scenario import LimitsSpec
from mainframe.zone import Zone
from minicity.arguments import Integer, out_file, text
from minicity.errors import InputError

SAMPLE = 0.01  # [m] drawing resolution along paths
LINE_HALF = 0.09  # [m] half length of a drawn stop / yield line
ARROW_EVERY = 1.2  # [m] direction arrows along each path


def configure(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="map_action", metavar="ACTION", parser_class=type(parser))
    sub.required = True
    check = sub.add_parser("check", help="print paths, zones and conflict points of a map")
    check.add_argument("map", metavar="MAP", help="shipped map name or YAML file")
    show = sub.add_parser("show", help="draw a map to a PNG file")
    show.add_argument("map", metavar="MAP", help="shipped map name or YAML file")
    show.add_argument("--out", type=out_file, required=True, help="PNG file to write")
    show.add_argument("--dpi", type=Integer(20, 1200), default=160, help="resolution (default 160)")
    export = sub.add_parser("export", help="write a map in another format (OpenDRIVE)")
    export.add_argument("map", metavar="MAP", help="shipped map name or YAML file")
    export.add_argument("--format", type=text, choices=["opendrive"], required=True,
                        help="opendrive: an OpenDRIVE 1.7 .xodr file")
    export.add_argument("--out", type=out_file, required=True, help="file to write")


def run(args: argparse.Namespace) -> int:
    roadmap = load_map(args.map)
    if args.map_action == "check":
        testbed = LimitsSpec()  # a scenario may set others; it checks the map against them
        check_speed_limits(roadmap, testbed.vmin, testbed.vmax)
        sys.stdout.write(summary(roadmap))
        return 0
    try:
        if args.map_action == "export":
            pathlib.Path(args.out).write_text(to_xodr(roadmap, date.today().isoformat()),
                                      encoding="utf-8")
        else:
            draw(roadmap, args.out, dpi=args.dpi)
    except OSError as exc:
        raise InputError(args.out, "--out", exc.strerror or str(exc)) from exc
    sys.stdout.write(f"wrote {args.out}\n")
    return 0


def summary(m: RoadMap) -> str:
    """A short text account of a map."""
    out = [f"map {m.name}  ({m.source})"]
    out.append(f"paths ({len(m.paths)}):")
    for pid, p in m.paths.items():
        kind = "closed" if p.closed else "open"
        out.append(f"  {pid:<6} {p.length:8.4f} m  {kind:<6}  {len(p.segments)} segments")
        for a, b, lim in p.speed_limits():
            out.append(f"         limit {lim:g} m/s on s {a:.4f} to {b:.4f}")
    for z in m.zones.values():
        out.append(f"zone {z.id} ({z.kind}): {len(z.paths)} paths, conflict points: "
                   f"{len(z.conflicts)}")
        out.append(f"  {'path':<6} {'entry s':>8} {'S':>8}  {'merging zone':<18} line")
        for zp in z.paths.values():
            line = "-" if zp.sign == "none" else f"{zp.sign} at {zp.stop_line:.3f}"
            pri = "  priority" if zp.priority else ""
            mz = f"[{zp.merging_zone[0]:.3f}, {zp.merging_zone[1]:.3f}]"
            out.append(f"  {zp.path:<6} {zp.entry_s:8.4f} {zp.length:8.4f}  {mz:<18} {line}{pri}")
        for c in z.conflicts:
            out.append(f"  {c.node:<4} {c.kind:<8} {c.path_i} s={c.s_i:.4f}  {c.path_j} "
                       f"s={c.s_j:.4f}  at ({c.x:.4f}, {c.y:.4f})")
    nxt = successors(m.segments)
    joints = sum(len(v) for v in nxt.values())
    forks = sum(1 for v in nxt.values() if len(v) > 1)
    joins = sum(1 for n in Counter(b for v in nxt.values() for b in v).values() if n > 1)
    out.append(f"road graph: {len(m.segments)} segments, {joints} joints, {forks} forks, "
               f"{joins} joins, dead ends: none")  # a dead end is refused on load
    misses = near_misses(m.paths)
    if not misses:
        out.append(f"near misses (paths within {CLEARANCE} m without a conflict point): none")
    for n in misses:
        out.append(f"near miss: {n.a} s={n.s_a:.3f} and {n.b} s={n.s_b:.3f} pass "
                   f"{n.distance:.3f} m apart at ({n.x:.3f}, {n.y:.3f})")
    outside = unzoned(m.paths, m.zones)
    if not outside:
        out.append("conflicts outside control zones: none")
    for u in outside:
        out.append(f"outside every zone: {u.kind} of {u.a} s={u.s_a:.3f} and {u.b} "
                   f"s={u.s_b:.3f} at ({u.x:.3f}, {u.y:.3f}): no vehicles on both")
    return "\n".join(out) + "\n"


def _xy(p: Path, s0: float, s1: float) -> tuple[list[float], list[float]]:
    n = max(int((s1 - s0) / SAMPLE), 1)
    poses = [p.pose(s0 + (s1 - s0) * k / n) for k in range(n + 1)]
    return [q.x for q in poses], [q.y for q in poses]


def draw(m: RoadMap, out: str, dpi: int = 160) -> None:
    """Paths (a colour each, arrows for direction), zones, merging zones, lines, conflicts.

    Where the conflict points crowd into a small part of the map (an intersection box), an
    inset magnifies that part and carries their labels.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tracks = {pid: _xy(p, 0.0, p.length) for pid, p in m.paths.items()}
    xs = [x for tx, _ in tracks.values() for x in tx]
    ys = [y for _, ty in tracks.values() for y in ty]
    w, h = max(xs) - min(xs) + 1.0, max(ys) - min(ys) + 1.0
    scale = min(13.0 / w, 10.0 / h, 2.5)
    fig, ax = plt.subplots(figsize=(max(w * scale, 5.0), max(h * scale, 3.5)))
    colours = plt.get_cmap("tab10" if len(m.paths) <= 10 else "tab20").colors
    colour = {pid: colours[i % len(colours)] for i, pid in enumerate(m.paths)}
    points = [(c.x, c.y) for z in m.zones.values() for c in z.conflicts]
    inset = _crowded(points, w, h)
    _draw_on(ax, m, tracks, colour, labels=inset is None)
    if inset is not None:
        (x0, x1, y0, y1) = inset
        box = _empty_corner(ax, xs, ys, min(xs), max(xs), min(ys), max(ys))
        sub = ax.inset_axes(box)
        _draw_on(sub, m, tracks, colour, labels=True, names=False)
        sub.set_xlim(x0, x1)
        sub.set_ylim(y0, y1)
        sub.set_aspect("equal")
        sub.tick_params(labelsize=6)
        ax.indicate_inset_zoom(sub, edgecolor="0.4")
    ax.legend(handles=_legend(m, colour), loc="upper left", bbox_to_anchor=(1.01, 1.0),
              fontsize=8, frameon=False)
    ax.set_aspect("equal")
    cy = 0.5 * (max(ys) + min(ys))  # a straight road still gets room for its labels
    if max(ys) - min(ys) < 1.5:
        ax.set_ylim(cy - 0.75, cy + 0.75)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{m.name}: {len(m.paths)} paths, conflict points: {len(points)}")
    fig.savefig(out, dpi=dpi, bbox_inches="tight")
    plt.close(fig)


def _crowded(points: list[tuple[float, float]], w: float, h: float
             ) -> tuple[float, float, float, float] | None:
    """Limits of an inset around the conflict points, if they crowd a small area."""
    if len(points) < 8:
        return None
    px, py = [p[0] for p in points], [p[1] for p in points]
    span = max(max(px) - min(px), max(py) - min(py)) + 1.0
    if span > 0.3 * max(w, h):
        return None
    cx, cy = (max(px) + min(px)) / 2.0, (max(py) + min(py)) / 2.0
    return cx - span / 2.0, cx + span / 2.0, cy - span / 2.0, cy + span / 2.0


def _empty_corner(ax: Any, xs: list[float], ys: list[float], x0: float, x1: float, y0: float,
                  y1: float) -> list[float]:
    """Inset bounds (axes fraction) in the corner that covers the fewest path points."""
    size = 0.42
    best: list[float] = [0.56, 0.02, size, size]
    fewest = math.inf
    lo, hi = 0.02, 0.98 - size  # clear of the axes frame and its tick labels
    for fx, fy in ((hi, lo), (lo, lo), (hi, hi), (lo, hi)):
        lx, hx = x0 + fx * (x1 - x0), x0 + (fx + size) * (x1 - x0)
        ly, hy = y0 + fy * (y1 - y0), y0 + (fy + size) * (y1 - y0)
        n = sum(1 for x, y in zip(xs, ys, strict=True) if lx <= x <= hx and ly <= y <= hy)
        if n < fewest:
            fewest, best = n, [fx, fy, size, size]
    return best


def _draw_on(ax: Any, m: RoadMap, tracks: dict[str, tuple[list[float], list[float]]],
             colour: dict[str, Any], labels: bool, names: bool = True) -> None:
    for z in m.zones.values():  # zone stretches under everything, merging zones on top
        for zp in z.paths.values():
            p = m.paths[zp.path]
            ax.plot(*_xy(p, zp.entry_s, zp.entry_s + zp.length), color="0.82", lw=9,
                    solid_capstyle="butt", zorder=1)
            a, b = zp.merging_zone
            if b > a:
                ax.plot(*_xy(p, zp.entry_s + a, zp.entry_s + b), color="#f4a261", lw=9,
                        alpha=0.55, solid_capstyle="butt", zorder=2)
    for p in m.paths.values():  # lower speed limits: a band, and the sign with its value
        for a, b, lim in p.speed_limits():
            ax.plot(*_xy(p, a, b), color="#2a9d8f", lw=5, alpha=0.45, solid_capstyle="butt",
                    zorder=2)
            q = p.pose(a)
            ax.annotate(f"{lim:g}", (q.x, q.y), xytext=(0, 14), textcoords="offset points",
                        ha="center", fontsize=6, color="#1d6f65", zorder=6,
                        bbox={"boxstyle": "circle,pad=0.2", "fc": "white", "ec": "#c0392b",
                              "lw": 1.0})
    for pid, p in m.paths.items():
        ax.plot(*tracks[pid], color=colour[pid], lw=1.6, zorder=3)
        _arrows(ax, p, colour[pid])
        for s0 in p.starts:
            q = p.pose(s0)
            ax.plot(q.x, q.y, marker="o", ms=2.0, color="0.35", zorder=4)
    if names:
        _path_names(ax, m, colour)
    for z in m.zones.values():
        _lines(ax, m, z)
        _conflicts(ax, z, labels)
        if names:
            _zone_label(ax, m, z)
    ax.grid(True, color="0.92", lw=0.5, zorder=0)


def _path_names(ax: Any, m: RoadMap, colour: dict[str, Any]) -> None:
    """Each path's name at its start; paths that start together share one label."""
    starts: dict[tuple[float, float], list[str]] = defaultdict(list)
    for pid, p in m.paths.items():
        q = p.pose(0.0)
        starts[(round(q.x, 3), round(q.y, 3))].append(pid)
    xs = [x for p in m.paths.values() for x in _xy(p, 0.0, p.length)[0]]
    lo, hi = min(xs), max(xs)
    for pids in starts.values():
        q = m.paths[pids[0]].pose(0.0)
        c = colour[pids[0]] if len(pids) == 1 else "0.2"
        # near the map's left or right edge the label reaches inwards, not off the axes
        ha = "left" if q.x < lo + 0.15 * (hi - lo) else (
            "right" if q.x > hi - 0.15 * (hi - lo) else "center")
        ax.annotate(" ".join(pids), (q.x, q.y), xytext=(-9 * math.cos(q.heading),
                    -9 * math.sin(q.heading)), textcoords="offset points", color=c,
                    fontsize=8.5, fontweight="bold", ha=ha, va="center", zorder=6,
                    bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": c, "lw": 0.8})


def _legend(m: RoadMap, colour: dict[str, Any]) -> list[Any]:
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], color=colour[pid], lw=2, label=f"path {pid}") for pid in m.paths]
    return handles + [
        Line2D([], [], color="0.82", lw=8, label="control zone"),
        Line2D([], [], color="#f4a261", lw=8, alpha=0.55, label="merging zone"),
        Line2D([], [], color="#d62828", lw=2.5, label="stop line"),
        Line2D([], [], color="#e9c46a", lw=2.5, label="yield line"),
        Line2D([], [], ls="", marker="X", color="k", label="crossing"),
        Line2D([], [], ls="", marker="^", color="#6a4c93", label="merge"),
        Line2D([], [], ls="", marker="v", color="#1982c4", label="diverge"),
        Line2D([], [], ls="", marker="o", ms=3, color="0.35", label="segment joint"),
    ] + ([Line2D([], [], color="#2a9d8f", lw=5, alpha=0.45, label="speed limit [m/s]")]
         if any(p.speed_limits() for p in m.paths.values()) else [])


def _arrows(ax: Any, p: Path, colour: Any) -> None:
    n = max(int(p.length / ARROW_EVERY), 1)
    for k in range(n):
        s = (k + 0.5) * p.length / n
        a, b = p.pose(s - 0.04), p.pose(s + 0.04)
        ax.annotate("", xy=(b.x, b.y), xytext=(a.x, a.y), zorder=5,
                    arrowprops={"arrowstyle": "-|>", "color": colour, "lw": 1.2,
                                "mutation_scale": 11})


def _lines(ax: Any, m: RoadMap, z: Zone) -> None:
    for zp in z.paths.values():
        if zp.sign == "none" or zp.stop_line is None:
            continue
        q = m.paths[zp.path].pose(zp.entry_s + zp.stop_line)
        nx, ny = -math.sin(q.heading) * LINE_HALF, math.cos(q.heading) * LINE_HALF
        ax.plot([q.x - nx, q.x + nx], [q.y - ny, q.y + ny], lw=2.5, zorder=5,
                color="#d62828" if zp.sign == "stop" else "#e9c46a", solid_capstyle="butt")


def _conflicts(ax: Any, z: Zone, labels: bool) -> None:
    """Markers per conflict; one label per place (several pairs may meet at one point)."""
    style = {"cross": ("X", "k"), "merge": ("^", "#6a4c93"), "diverge": ("v", "#1982c4")}
    places: dict[tuple[float, float], list[str]] = defaultdict(list)
    for c in z.conflicts:
        marker, col = style[c.kind]
        ax.plot(c.x, c.y, marker=marker, color=col, ms=6, zorder=7, mec="white", mew=0.6)
        places[(round(c.x, 3), round(c.y, 3))].append(c.node)
    if not labels:
        return
    for k, ((x, y), names) in enumerate(places.items()):  # alternate above / below
        ax.annotate(",".join(names), (x, y), xytext=(4, 4 if k % 2 == 0 else -10),
                    textcoords="offset points", fontsize=6.5, zorder=8,
                    bbox={"boxstyle": "round,pad=0.1", "fc": "white", "ec": "none",
                          "alpha": 0.75})


def _zone_label(ax: Any, m: RoadMap, z: Zone) -> None:
    zp = next(iter(z.paths.values()))
    q = m.paths[zp.path].pose(zp.entry_s)
    ax.annotate(f"zone {z.id}", (q.x, q.y), xytext=(0, -22), textcoords="offset points",
                fontsize=8, style="italic", color="0.3", ha="center", zorder=6)
