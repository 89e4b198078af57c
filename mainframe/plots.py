"""The paper's figures for a run, from its log: speed against position on each path, time
against position with the conflict points' occupancy, planned against achieved exit times."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from mainframe.results import NS, read_log  # noqa: E402
from mainframe.scenario import Scenario  # noqa: E402
from vehicle_agent.bodies import FRONT_OFFSET  # noqa: E402

COLORS = plt.rcParams["axes.prop_cycle"].by_key()["color"]


def _zone_tracks(scenario: Scenario, mcap: Path, window: tuple[int, int], prefix: str
                 ) -> tuple[dict[str, list[tuple[float, float, float]]], int]:
    """Per vehicle: (t [s from epoch], zone-local s of the front bumper, v) inside zones."""
    log = read_log(mcap, prefix, *window)
    out: dict[str, list[tuple[float, float, float]]] = {}
    for v in scenario.spec.vehicles:
        path = scenario.road.paths[v.path]
        zones = [(z.paths[v.path].entry_s, z.paths[v.path].length)
                 for z in scenario.road.zones.values() if v.path in z.paths]
        track, hint = [], None
        for t, x, y, yaw, speed in log.truth.get(f"car{v.id}", []):
            pr = path.project(x, y, yaw, hint=hint)
            hint = pr.s
            front = pr.s + FRONT_OFFSET
            for entry, length in zones:
                local = path.delta(entry, front) if path.closed else front - entry
                if 0.0 <= local <= length:
                    track.append(((t - log.epoch_ns) / NS, local, speed))
        out[v.id] = track
    return out, log.epoch_ns


def plot_all(scenario: Scenario, mcap: Path, windows: list[tuple[int, int]],
             results: list[dict[str, Any]], out: Path, prefix: str = "minicity") -> list[Path]:
    """Write the three figures of the first run (exit times: every run) into `out`."""
    tracks, _ = _zone_tracks(scenario, mcap, windows[0], prefix)
    paths = sorted({v.path for v in scenario.spec.vehicles})
    by_path = {p: [v.id for v in scenario.spec.vehicles if v.path == p] for p in paths}
    files = []

    fig, axes = plt.subplots(len(paths), 1, figsize=(8, 2.4 * len(paths)), sharex=True,
                             squeeze=False)
    for ax, p in zip(axes[:, 0], paths, strict=True):
        for i, vid in enumerate(by_path[p]):
            tr = tracks[vid]
            ax.plot([s for _, s, _ in tr], [v for *_, v in tr], ".", ms=1.5,
                    color=COLORS[i % len(COLORS)], label=f"CAV {vid}")
        lim = scenario.spec.limits
        ax.axhline(lim.vmax, color="k", lw=0.8, ls="--")
        ax.axhline(lim.vmin, color="k", lw=0.8, ls=":")
        ax.set_ylabel(f"{p}: v [m/s]")
        ax.legend(loc="lower right", fontsize=7, markerscale=6)
    axes[-1, 0].set_xlabel("position in control zone [m] (front bumper)")
    fig.suptitle(f"{scenario.name}: speed against position (vmin dotted, vmax dashed)")
    files.append(_save(fig, out / "speed_vs_position.png"))

    fig, axes = plt.subplots(len(paths), 1, figsize=(8, 2.6 * len(paths)), squeeze=False)
    for ax, p in zip(axes[:, 0], paths, strict=True):
        for i, vid in enumerate(by_path[p]):
            tr = tracks[vid]
            ax.plot([t for t, _, _ in tr], [s for _, s, _ in tr], "-", lw=1.2,
                    color=COLORS[i % len(COLORS)], label=f"CAV {vid}")
        for zone in scenario.road.zones.values():
            for c in zone.conflicts_of(p):
                ax.axhline(c.s_i, color="grey", lw=0.6)
                ax.text(ax.get_xlim()[0], c.s_i, f" {c.node} ({c.kind} {c.path_j})",
                        fontsize=6, va="bottom", color="grey")
        # who occupies each conflict point when: the other paths' passes as bands
        for q in paths:
            if q == p:
                continue
            for zone in scenario.road.zones.values():
                for c in zone.conflicts_of(p):
                    if c.path_j != q:
                        continue
                    for vid in by_path[q]:
                        times = [t for t, s, _ in tracks[vid] if abs(s - c.s_j) < 0.1]
                        if times:
                            ax.plot([min(times), max(times)], [c.s_i, c.s_i], lw=4, alpha=0.35,
                                    color="tab:red")
        ax.set_ylabel(f"{p}: s [m]")
        ax.legend(loc="upper left", fontsize=7)
    axes[-1, 0].set_xlabel("time [s] (red: another path's CAV at the conflict point)")
    fig.suptitle(f"{scenario.name}: position against time, conflict-point occupancy")
    files.append(_save(fig, out / "time_vs_position.png"))

    fig, ax = plt.subplots(figsize=(9, 4))
    labels, x = [], 0
    for r in results:
        for v in r["vehicles"]:
            for p in v["passes"]:
                if "planned_exit_s" not in p:
                    continue
                entry = p["planned_exit_s"] - p["planned_T_s"]
                for lo, hi in p.get("feasible_T_s", []):
                    ax.plot([x, x], [entry + lo, entry + hi], color="tab:green", lw=6, alpha=0.3)
                ax.plot(x, p["planned_exit_s"], "o", color="tab:blue", ms=5)
                if "actual_exit_s" in p:
                    ax.plot(x, p["actual_exit_s"], "x", color="tab:red", ms=6)
                labels.append(f"{v['id']}" + (f"/{r['seed']}" if len(results) > 1 else ""))
                x += 1
    ax.set_xticks(range(len(labels)), labels, fontsize=6, rotation=90)
    ax.set_xlabel("CAV" + ("/seed" if len(results) > 1 else ""))
    ax.set_ylabel("exit time [s]")
    ax.set_title("planned (o) and achieved (x) exit times; green: feasible range of the plan")
    files.append(_save(fig, out / "exit_times.png"))
    return files


def _save(fig: Any, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
