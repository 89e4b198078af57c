"""`minicity compare OPT_DIR BASE_DIR --out DIR [--path P]`: two runs of one scenario side by
side, as the paper shows its corridor — the ego cars' speed against their position along the
whole path, optimal and baseline on one axes, the control zones shaded, the stop and yield
lines dashed.

Each DIR is a `minicity run` output (results.json, run.mcap); the first run of each is
compared. The ego path is the one through the most control zones (the corridor's E) unless
`--path` names one. DIR gets ego_speed.png and compare.json: per ego car and controller, the
mean speed, stops, travel time along the path and the energy J = ½∫u² dt over its passes.
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from mainframe import plots  # noqa: E402
from mainframe.results import read_log, samples_of  # noqa: E402
from mainframe.roadmap import Path as RoadPath  # noqa: E402
from mainframe.scenario import Scenario, load_scenario  # noqa: E402
from minicity.arguments import out_dir  # noqa: E402
from minicity.errors import InputError  # noqa: E402

STYLE = {"optimal": ("tab:blue", "-"), "baseline": ("tab:orange", "--")}


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("optimal", metavar="OPT_DIR",
                        help="a run of the scenario under optimal control (its results.json)")
    parser.add_argument("baseline", metavar="BASE_DIR",
                        help="a run of the same scenario under its baseline")
    parser.add_argument("--out", type=out_dir, required=True,
                        help="directory for ego_speed.png and compare.json")
    parser.add_argument("--path", help="the ego path (default: the one through most zones)")
    parser.add_argument("--prefix", default="minicity", help="key prefix of the runs")


def _results(d: str) -> dict[str, Any]:
    path = Path(d) / "results.json"
    try:
        res = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise InputError(str(path), "", f"not a run's results: {exc}") from None
    missing = [k for k in ("scenario", "controller", "vehicles")
               if not isinstance(res, dict) or k not in res]
    if missing:
        raise InputError(str(path), missing[0], "missing: not a run's results")
    if not (Path(d) / "run.mcap").exists():
        raise InputError(str(Path(d) / "run.mcap"), "", "no such file: the run's log")
    return res


def ego_path(scenario: Scenario, name: str | None) -> str:
    """`name`, checked, or the path of the scenario's cars through the most zones."""
    used = {v.path for v in scenario.spec.vehicles}
    if name is not None:
        if name not in used:
            raise InputError("--path", "", f"no car of {scenario.name} drives {name!r} "
                             f"(theirs: {', '.join(sorted(used))})")
        return name
    return plots.ego_path(scenario)


def run(args: argparse.Namespace) -> int:
    runs = {"optimal": _results(args.optimal), "baseline": _results(args.baseline)}
    names = {r["scenario"] for r in runs.values()}
    if len(names) != 1:
        both = " vs ".join(sorted(names))
        raise InputError(args.baseline, "results.json",
                         f"another scenario ({both}): compare two runs of one scenario")
    for want, res in runs.items():
        if res["controller"] != want:
            d = args.optimal if want == "optimal" else args.baseline
            raise InputError(str(Path(d) / "results.json"), "controller",
                             f"{res['controller']}, expected {want}")
        if len(res.get("seeds", [])) > 1:  # their logs hold every run: tracks would mix
            d = args.optimal if want == "optimal" else args.baseline
            raise InputError(str(Path(d) / "results.json"), "seeds", f"{len(res['seeds'])} "
                             "runs; compare takes one run each (run with --runs 1)")
    scenario = load_scenario(names.pop())
    ego = ego_path(scenario, args.path)
    path = scenario.road.paths[ego]
    cars = [v.id for v in scenario.spec.vehicles if v.path == ego]
    tracks: dict[str, dict[str, list[tuple[float, float, float]]]] = {}
    for ctrl, d in (("optimal", args.optimal), ("baseline", args.baseline)):
        log = read_log(Path(d) / "run.mcap", args.prefix)
        seen = samples_of(log)
        tracks[ctrl] = {c: plots.along(seen.get(f"car{c}", []), path) for c in cars}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    report = {"scenario": scenario.name, "path": ego, "cars": cars,
              "by_controller": {ctrl: _summary(runs[ctrl], tracks[ctrl], cars, path)
                                for ctrl in runs}}
    (out / "compare.json").write_text(json.dumps(report, indent=2))
    figure(scenario, ego, tracks, out / "ego_speed.png")
    print(table(report))
    print(f"\nwrote {out / 'ego_speed.png'}, {out / 'compare.json'}")
    return 0


def _summary(res: dict[str, Any], tracks: dict[str, list[tuple[float, float, float]]],
             cars: list[str], path: RoadPath) -> dict[str, Any]:
    rows = {v["id"]: v for v in res["vehicles"] if v["id"] in cars}
    per: dict[str, Any] = {}
    for c in cars:
        tr = [p for p in tracks[c] if 0.0 <= p[1] <= path.length]
        moving = [p for p in tr if p[2] > 0.02]
        passes = rows.get(c, {}).get("passes", [])
        energies = [p["energy_actual"] for p in passes if p.get("energy_actual") is not None]
        per[c] = {
            "vavg_zones": rows.get(c, {}).get("vavg"),
            "v_mean_path": statistics.fmean(p[2] for p in tr) if tr else None,
            "stops": rows.get(c, {}).get("stops"),
            "travel_s": (moving[-1][0] - moving[0][0]) if len(moving) > 1 else None,
            "energy_actual": sum(energies) if energies else None,
        }

    def mean(key: str) -> float | None:
        vals = [p[key] for p in per.values() if p[key] is not None]
        return statistics.fmean(vals) if vals else None

    return {"cars": per, "vavg_zones": mean("vavg_zones"), "v_mean_path": mean("v_mean_path"),
            "stops": sum(p["stops"] or 0 for p in per.values()),
            "travel_s": mean("travel_s"), "energy_actual": mean("energy_actual")}


def figure(scenario: Scenario, ego: str, tracks: dict[str, dict[str, list]], to: Path) -> None:
    """Speed against position along the whole ego path, both controllers on one axes."""
    fig, ax = plt.subplots(figsize=(11, 4.2))
    path = scenario.road.paths[ego]
    top = 1.15 * max([scenario.spec.limits.vmax] + [v for by_car in tracks.values()
                                                     for tr in by_car.values()
                                                     for _, s, v in tr
                                                     if 0.0 <= s <= path.length])
    for zid, zone in scenario.road.zones.items():
        zp = zone.paths.get(ego)
        if zp is None:
            continue
        ax.axvspan(zp.entry_s, zp.entry_s + zp.length, color="0.9", zorder=0)
        ax.text(zp.entry_s + zp.length / 2, top * 0.95, zid, ha="center", fontsize=8)
        if zp.stop_line is not None and zp.sign != "none":
            x = zp.entry_s + zp.stop_line
            ax.axvline(x, color="0.3", ls=":", lw=1.0)
            ax.text(x, top * 0.88, f" {zp.sign}", fontsize=7, color="0.3")
    for ctrl, by_car in tracks.items():
        color, ls = STYLE[ctrl]
        fade = 0.6 / max(len(by_car) - 1, 1)  # the first car darkest, the last at 0.4
        for i, (car, tr) in enumerate(by_car.items()):
            pts = [(s, v) for _, s, v in tr if 0.0 <= s <= path.length]
            ax.plot([s for s, _ in pts], [v for _, v in pts], ls=ls, lw=1.0, color=color,
                    alpha=1.0 - fade * i, label=f"{ctrl}, car {car}")
    for n, (sa, sb, cap) in enumerate(path.speed_limits()):
        ax.hlines(cap, sa, sb, color="#c0392b", lw=1.4, ls="-.",
                  label="speed limit" if n == 0 else None)
    ax.set_xlim(0, path.length)
    ax.set_ylim(0, top)
    ax.axhline(scenario.spec.limits.vmax, color="0.5", lw=0.6, ls="--")
    ax.set_xlabel(f"position along path {ego} [m] (front bumper; zones shaded, stop and "
                  "yield lines dotted, vmax dashed)")
    ax.set_ylabel("speed [m/s]")
    ax.set_title(f"{scenario.name}: the ego cars on {ego}, optimal against baseline")
    ax.legend(fontsize=7, ncol=1, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    fig.tight_layout()
    fig.savefig(to, dpi=110)
    plt.close(fig)


def table(report: dict[str, Any]) -> str:
    def f(x: Any, spec: str) -> str:
        return "-" if x is None else format(x, spec)

    lines = [f"{report['scenario']}, ego path {report['path']} (cars "
             f"{', '.join(report['cars'])})",
             f"{'controller':>10} {'vavg zones':>11} {'v along path':>13} {'stops':>6} "
             f"{'travel s':>9} {'J m²/s³':>9}"]
    for ctrl, s in report["by_controller"].items():
        lines.append(f"{ctrl:>10} {f(s['vavg_zones'], '.3f'):>11} "
                     f"{f(s['v_mean_path'], '.3f'):>13} {s['stops']:>6} "
                     f"{f(s['travel_s'], '.1f'):>9} {f(s['energy_actual'], '.4f'):>9}")
    return "\n".join(lines)

