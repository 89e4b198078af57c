"""The paper's figures for a run, from its log's motion-capture poses (as a lab with real cars
has them): speed against position in each zone over every run, time against position with the
conflict points' occupancy, planned against achieved exit times sorted by departure, and — for
a corridor — the ego cars' time against position along the whole corridor."""

from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402

from mainframe.results import NS, Sample, read_log, samples_of  # noqa: E402
from mainframe.roadmap import Path as RoadPath  # noqa: E402
from mainframe.scenario import Scenario  # noqa: E402
from mainframe.world import LANE_HALF_WIDTH  # noqa: E402
from vehicle_agent.bodies import FRONT_OFFSET  # noqa: E402
from vehicle_agent.car import LAB_CAR  # noqa: E402

COLORS = plt.rcParams["axes.prop_cycle"].by_key()["color"]
BIN_M = 0.02  # [m] the speed band's resolution along a zone
BAND_ROWS = 10  # speed-band panels in one column
LABEL_CLEARANCE = 0.2  # [m] conflict points nearer in s than this share one label
Track = list[tuple[float, str, float, float]]  # (t s from the epoch, zone, zone-local s, v)


def zone_tracks(scenario: Scenario, samples: dict[str, list[Sample]], epoch_ns: int
                ) -> dict[str, Track]:
    """Per vehicle: its samples inside control zones, at the front bumper."""
    out: dict[str, Track] = {}
    for v in scenario.spec.vehicles:
        path = scenario.road.paths[v.path]
        zones = [(zid, z.paths[v.path].entry_s, z.paths[v.path].length)
                 for zid, z in scenario.road.zones.items() if v.path in z.paths]
        track: Track = []
        for t, s, speed in along(samples.get(f"car{v.id}", []), path):
            for zid, entry, length in zones:
                local = (s - entry) % path.length if path.closed else s - entry
                if 0.0 <= local <= length:
                    track.append((t - epoch_ns / NS, zid, local, speed))
        out[v.id] = track
    return out


def along(samples: list[Sample], path: RoadPath) -> list[tuple[float, float, float]]:
    """(t s, front bumper s along the path, v) for every sample of a car."""
    out, hint = [], None
    for t, x, y, yaw, v in samples:
        pr = path.project(x, y, yaw, hint=hint)
        hint = pr.s
        out.append((t / NS, pr.s + FRONT_OFFSET, v))
    return out


def ego_path(scenario: Scenario) -> str:
    """The path of the scenario's cars through the most zones (the corridor's E)."""
    used = {v.path for v in scenario.spec.vehicles}
    zones = scenario.road.zones.values()
    return max(sorted(used), key=lambda p: sum(p in z.paths for z in zones))


def plot_all(scenario: Scenario, mcap: Path, windows: list[tuple[int, int]],
             results: list[dict[str, Any]], out: Path, prefix: str = "minicity") -> list[Path]:
    """Write the figures into `out`: speed bands and exit times over every run, the time
    plots of the first."""
    runs = []
    for window in windows:
        log = read_log(mcap, prefix, *window)
        runs.append((log, zone_tracks(scenario, samples_of(log), log.epoch_ns)))
    files = [speed_bands(scenario, [tr for _, tr in runs], out / "speed_vs_position.png"),
             time_vs_position(scenario, runs[0][1], out / "time_vs_position.png"),
             exit_times(results, out / "exit_times.png")]
    ego = ego_path(scenario)
    if sum(ego in z.paths for z in scenario.road.zones.values()) > 1:
        log = runs[0][0]
        files.append(corridor(scenario, ego, samples_of(log), log.epoch_ns,
                              out / "corridor_time_vs_position.png"))
    return files


def speed_bands(scenario: Scenario, runs: list[dict[str, Track]], to: Path) -> Path:
    """Per path and zone: the range (min–max) and the mean of the speed at each position,
    over every car on the path in every run."""
    rows = [(p, zid) for zid, z in scenario.road.zones.items() for p in sorted(z.paths)
            if any(v.path == p for v in scenario.spec.vehicles)]
    # one column up to BAND_ROWS panels; a city's dozens of zone paths side by side
    ncols = math.ceil(len(rows) / BAND_ROWS)
    nrows = math.ceil(len(rows) / ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(8 if ncols == 1 else 4.6 * ncols,
                                                    1.9 * nrows + 0.8), squeeze=False)
    panels = [axes[k % nrows, k // nrows] for k in range(len(rows))]  # down each column
    for ax in axes.flat:
        ax.set_visible(any(ax is q for q in panels))
    lim = scenario.spec.limits
    for k, (ax, (p, zid)) in enumerate(zip(panels, rows, strict=True)):
        bins: dict[int, list[float]] = defaultdict(list)
        for tracks in runs:
            for v in scenario.spec.vehicles:
                if v.path == p and not v.human:
                    for _, z, s, speed in tracks.get(v.id, []):
                        if z == zid:
                            bins[int(s // BIN_M)].append(speed)
        xs = sorted(bins)
        centres = [(i + 0.5) * BIN_M for i in xs]
        color = COLORS[k % len(COLORS)]
        ax.fill_between(centres, [min(bins[i]) for i in xs], [max(bins[i]) for i in xs],
                        color=color, alpha=0.3, lw=0, label="range")
        ax.plot(centres, [sum(bins[i]) / len(bins[i]) for i in xs], color=color, lw=1.2,
                label="mean")
        ax.axhline(lim.vmax, color="k", lw=0.8, ls="--")
        ax.axhline(lim.vmin, color="k", lw=0.8, ls=":")
        for n, (sa, sb, cap) in enumerate(scenario.road.zones[zid].paths[p].speed_limits):
            ax.hlines(cap, sa, sb, color="#c0392b", lw=1.4, ls="-.",
                      label="speed limit" if n == 0 else None)
        ax.set_xlim(0, scenario.road.zones[zid].paths[p].length)
        ax.set_ylim(0, 1.15 * lim.vmax)
        ax.set_ylabel(f"{p} in {zid}\nv [m/s]", fontsize=8)
        ax.legend(loc="lower right", fontsize=7)
    for col in range(ncols):
        last = min(len(rows) - 1, (col + 1) * nrows - 1)
        panels[last].set_xlabel("position in control zone [m] (front bumper)")
    fig.suptitle(f"{scenario.name}: speed against position over {len(runs)} run"
                 f"{'s' if len(runs) > 1 else ''} (vmin dotted, vmax dashed)", fontsize=10)
    return _save(fig, to)


def time_vs_position(scenario: Scenario, tracks: dict[str, Track], to: Path) -> Path:
    """Per path: each car's zone-local position against time, and when a car of another path
    is at each of the path's conflict points."""
    paths = sorted({v.path for v in scenario.spec.vehicles})
    by_path = {p: [v.id for v in scenario.spec.vehicles if v.path == p] for p in paths}
    fig, axes = plt.subplots(len(paths), 1, figsize=(8, 2.6 * len(paths)), squeeze=False)
    for ax, p in zip(axes[:, 0], paths, strict=True):
        for i, vid in enumerate(by_path[p]):
            pts = _split([(t, s) for t, _, s, _ in tracks[vid]])
            ax.plot(*pts, "-", lw=1.2, color=COLORS[i % len(COLORS)], label=f"CAV {vid}")
        labels: dict[float, list[str]] = {}  # points at one height (other zones): one label
        for zid, zone in scenario.road.zones.items():
            for c in zone.conflicts_of(p):
                if c.kind == "diverge":
                    continue
                ax.axhline(c.s_i, color="grey", lw=0.6)
                at = next((h for h in labels if abs(h - c.s_i) < LABEL_CLEARANCE), c.s_i)
                name = f"{c.node} ({c.kind} {c.path_j})"
                labels.setdefault(at, []).append(
                    f"{zid} {name}" if len(scenario.road.zones) > 1 else name)
                for vid in by_path.get(c.path_j, []):
                    for a, b in occupied(tracks[vid], zid, c.s_j):
                        ax.plot([a, b], [c.s_i, c.s_i], lw=4, alpha=0.35, color="tab:red")
        for at, names in labels.items():
            ax.text(ax.get_xlim()[0], at, " " + ", ".join(names), fontsize=6, va="bottom",
                    color="grey")
        ax.set_ylabel(f"{p}: s [m]")
        ax.legend(loc="lower right", fontsize=7)  # clear of the curves and the point labels
    axes[-1, 0].set_xlabel("time [s] (red: another path's CAV at the conflict point)")
    fig.suptitle(f"{scenario.name}: position against time, conflict-point occupancy")
    return _save(fig, to)


def occupied(track: Track, zone: str, s: float, length: float = LAB_CAR.length,
             margin: float = 0.0) -> list[tuple[float, float]]:
    """[t_from, t_to] intervals in which the car's body, `margin` added at either end, covers
    zone-local point `s` (its front bumper between s − margin and s + length + margin)."""
    out: list[tuple[float, float]] = []
    for t, z, front, _ in track:
        if z != zone or not s - margin <= front <= s + length + margin:
            continue
        if out and t - out[-1][1] < 0.5:
            out[-1] = (out[-1][0], t)
        else:
            out.append((t, t))
    return out


def exit_times(results: list[dict[str, Any]], to: Path) -> Path:
    """Planned and achieved exit times with each plan's admissible range, sorted by departure
    within each run (experiment), as the paper shows them."""
    fig, ax = plt.subplots(figsize=(max(6.0, 1.5 + 0.16 * _passes(results)), 4.2))
    labels, x = [], 0
    for n, r in enumerate(results):
        planned = [(v["id"], p) for v in r["vehicles"] for p in v["passes"]
                   if "planned_exit_s" in p]
        planned.sort(key=lambda vp: vp[1].get("actual_exit_s", vp[1]["planned_exit_s"]))
        if n:
            ax.axvline(x - 0.5, color="0.6", lw=0.8, ls="--")
        if planned:
            ax.text(x - 0.4, 1.0, f"seed {r['seed']}", transform=ax.get_xaxis_transform(),
                    fontsize=7, va="bottom")
        for vid, p in planned:
            entry = p["planned_exit_s"] - p["planned_T_s"]
            for lo, hi in p.get("feasible_T_s", []):
                top = hi if math.isfinite(hi) else 2.0 * p["planned_T_s"]
                ax.plot([x, x], [entry + lo, entry + top],
                        color="tab:green", lw=5, alpha=0.3, solid_capstyle="butt")
            ax.plot(x, p["planned_exit_s"], "o", color="tab:blue", ms=4, mfc="none")
            if "actual_exit_s" in p:
                ax.plot(x, p["actual_exit_s"], "x", color="tab:red", ms=4)
            labels.append(vid)
            x += 1
    ax.set_xticks(range(len(labels)), labels, fontsize=6, rotation=90 if x > 40 else 0)
    ax.set_xlim(-0.8, max(x, 1) - 0.2)
    ax.set_xlabel("CAV, in order of departure within each run")
    ax.set_ylabel("exit time [s from the run's start]")
    ax.set_title("planned (o) and achieved (x) exit times; green: the plan's admissible range",
                 fontsize=9, pad=14)
    return _save(fig, to)


def _passes(results: list[dict[str, Any]]) -> int:
    return sum("planned_exit_s" in p for r in results for v in r["vehicles"]
               for p in v["passes"])


def corridor(scenario: Scenario, ego: str, samples: dict[str, list[Sample]], epoch_ns: int,
             to: Path) -> Path:
    """Time against position along the whole ego path: the ego cars solid, cars that merge
    onto it dashed while on it, and a box wherever another path's car covers one of the ego
    path's conflict points (an ego line through a box would be a collision)."""
    path = scenario.road.paths[ego]
    t0 = epoch_ns / NS
    fig, ax = plt.subplots(figsize=(11, 7.5))
    for zid, zone in scenario.road.zones.items():
        zp = zone.paths.get(ego)
        if zp is None:
            continue
        end = zp.entry_s + zp.length
        spans = [(zp.entry_s, end)] if not path.closed or end <= path.length else [
            (zp.entry_s, path.length), (0.0, end - path.length)]  # a zone over a loop's start
        for a, b in spans:
            ax.axhspan(a, b, color="0.93", zorder=0)
        a, b = max(spans, key=lambda ab: ab[1] - ab[0])
        ax.text(1.0, (a + b) / 2, f" {zid}", transform=ax.get_yaxis_transform(),
                fontsize=8, va="center")
    egos = [v.id for v in scenario.spec.vehicles if v.path == ego]
    for i, vid in enumerate(egos):
        pts = _split([(t - t0, s) for t, s, _ in along(samples.get(f"car{vid}", []), path)
                      if 0.0 <= s <= path.length])
        ax.plot(*pts, "-", lw=1.4, color=COLORS[i % len(COLORS)], label=f"ego CAV {vid}")
    others = [v for v in scenario.spec.vehicles if v.path != ego]
    merging = 0
    for v in others:
        pts = _split(_on_path(samples.get(f"car{v.id}", []), path, t0))
        if pts[0]:
            ax.plot(*pts, "--", lw=0.9, color="0.35",
                    label="CAVs merging onto the ego path" if not merging else None)
            merging += 1
    tracks = zone_tracks(scenario, samples, epoch_ns)
    gamma = scenario.safety.gamma
    boxes = 0
    for zid, zone in scenario.road.zones.items():
        zp = zone.paths.get(ego)
        if zp is None:
            continue
        for c in zone.conflicts_of(ego):
            if c.kind == "diverge":
                continue
            at = path.wrap(zp.entry_s + c.s_i)
            for v in others:
                if v.path != c.path_j:
                    continue
                for a, b in occupied(tracks[v.id], zid, c.s_j, margin=gamma):
                    ax.add_patch(Rectangle(
                        (a, at - gamma), max(b - a, 0.05), LAB_CAR.length + 2 * gamma,
                        facecolor=(0.84, 0.15, 0.16, 0.35), edgecolor="tab:red", lw=0.8,
                        label="conflict point held by another CAV (body ± γ)" if not boxes
                        else None))
                    boxes += 1
    ax.set_ylim(0, path.length)
    ax.set_xlabel("time [s from the run's start]")
    ax.set_ylabel(f"position along {ego} [m] (front bumper; zones shaded)")
    ax.set_title(f"{scenario.name}: the ego cars through the corridor, and who else holds "
                 "its conflict points", fontsize=10)
    ax.legend(fontsize=7, loc="upper left")
    return _save(fig, to)


def _on_path(samples: list[Sample], path: RoadPath, t0: float) -> list[tuple[float, float]]:
    """(t, s) of another car's samples while it drives on `path` (in its lane, its way)."""
    out, hint = [], None
    for t, x, y, yaw, _ in samples:
        pr = path.project(x, y, yaw, hint=hint)
        hint = pr.s  # off the path, the nearest point on it: where a merging car joins
        if pr.distance <= LANE_HALF_WIDTH and abs(pr.heading_error) < 0.6:
            out.append((t / NS - t0, pr.s + FRONT_OFFSET))
    return out


def _split(pts: list[tuple[float, float]], gap_s: float = 0.5
           ) -> tuple[list[float], list[float]]:
    """x and y lists with a NaN wherever time jumps (a line is not drawn across a gap or from
    one zone pass to the next)."""
    xs: list[float] = []
    ys: list[float] = []
    for t, s in pts:
        if xs and (t - xs[-1] > gap_s or abs(s - ys[-1]) > 0.5):
            xs.append(math.nan)
            ys.append(math.nan)
        xs.append(t)
        ys.append(s)
    return xs, ys


def _save(fig: Any, path: Path) -> Path:
    # tight_layout leaves the suptitle out: keep half an inch for it above the panels
    top = 1.0 - 0.45 / fig.get_figheight() if fig.get_suptitle() else 1.0
    fig.tight_layout(rect=(0.0, 0.0, 1.0, top))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
