"""`minicity campaign SCENARIO --delay-ms … --loss … --mode hil|sim --out DIR`: fault campaigns,
and with `--penetration SHARES` studies of the CAV share in mixed traffic.

One experiment per grid cell (delay × loss × burst length, every seed), the faults applied to
the chosen links from the run's start, each cell scored like any run. DIR gets
`campaign.json` (per cell: the fault settings and the run's summary), `campaign.md` (a table),
heat maps of collisions, min gap, vavg, stops and exit-time RMSE, and `cells/<cell>/` with
each cell's run.mcap and results.json. A run the safety monitor stops is scored from its log
and named in the cell; the campaign goes on.

With `--penetration`, each share is a cell (times each fault cell; no faults unless asked):
per seed, that share of the scenario's cars are CAVs and the rest scripted humans
(lab/penetration.py), each seed's fleet a run of its own in `cells/<cell>/seed<k>/`; the cell
is scored over every vehicle (throughput, travel time, stops, energy, collisions, min gap),
and `penetration.png` draws each against the share.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import msgspec

from lab.penetration import cav_ids, fleet
from lab.runner import RunFailedError, combine, experiment
from lab.security import private_lab
from mainframe.scenario import Scenario, load_scenario
from minicity.arguments import Integer, Real, out_dir
from minicity.errors import InputError
from minicity.shell import setup_logging
from schemas.admin import FaultRule, GilbertElliott

log = logging.getLogger("lab.campaign")

# The links a campaign can disturb, as key expressions under the prefix.
LINKS: dict[str, tuple[str, ...]] = {
    "v2i": ("vehicle/*/reference", "vehicle/*/status"),  # mainframe ↔ cars
    "v2v": ("vehicle/*/v2v",),  # car ↔ car: a platoon's feed-forward
    "mocap": ("mocap/*", "scene/*"),  # the mocap bridge → the agents and the mainframe
    "station": ("vehicle/*/manual",),  # driver stations → their cars
}


@dataclass(frozen=True, slots=True)
class Cell:
    delay_ms: float
    loss: float
    burst: float  # mean length of a loss burst in messages (1: independent losses)

    @property
    def label(self) -> str:
        return f"d{self.delay_ms:g}-l{self.loss:g}-b{self.burst:g}"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", help="scenario name (mainframe/scenarios/NAME.yaml) or file")
    parser.add_argument("--out", type=out_dir, required=True,
                        help="directory for campaign.json and cells")
    parser.add_argument("--delay-ms", help="delays, comma-separated (default 0,50,100,200; "
                        "with --penetration 0)")
    parser.add_argument("--jitter-ms", type=Real(0, 600_000), default=0.0,
                        help="Gaussian jitter on every delay (std. deviation)")
    parser.add_argument("--loss", help="loss probabilities (default 0,0.1,0.3; with "
                        "--penetration 0)")
    parser.add_argument("--burst", default="1",
                        help="mean loss-burst lengths in messages (1: independent losses; "
                             "> 1: Gilbert-Elliott bursts with the same mean loss)")
    parser.add_argument("--links", default="v2i,mocap",
                        help=f"links to disturb, comma-separated: {', '.join(LINKS)}")
    parser.add_argument("--mode", choices=["hil", "sim"], default="sim")
    parser.add_argument("--seed", type=Integer(0), default=1, help="first seed")
    parser.add_argument("--runs", type=Integer(1, 1000), default=1, help="seeds per cell")
    parser.add_argument("--variant", help="one of the scenario's variants")
    parser.add_argument("--prefix", default="minicity", help="key prefix of the runs")
    parser.add_argument("--penetration", metavar="SHARES",
                        help="CAV shares in [0, 1], comma-separated: that share of the cars are "
                             "CAVs, the others scripted humans (drawn per seed)")
    parser.add_argument("--seeds", type=Integer(1, 1000), dest="runs", default=argparse.SUPPRESS,
                        help="seeds per cell (the same as --runs)")


def _numbers(arg: str, text: str, low: float, high: float) -> list[float]:
    try:
        values = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise InputError(arg, "", f"expected comma-separated numbers, got {text!r}") from None
    if not values:
        raise InputError(arg, "", "no values")
    for v in values:
        if not low <= v <= high:  # NaN too
            raise InputError(arg, "", f"{v:g} is outside [{low:g}, {high:g}]")
    return values


def grid(args: argparse.Namespace) -> list[Cell]:
    quiet = bool(args.penetration)  # a share study: no faults unless asked for
    delays = _numbers("--delay-ms", args.delay_ms or ("0" if quiet else "0,50,100,200"),
                      0.0, 10_000.0)
    losses = _numbers("--loss", args.loss or ("0" if quiet else "0,0.1,0.3"), 0.0, 1.0)
    bursts = _numbers("--burst", args.burst, 1.0, 1e6)
    return [Cell(d, p, b) for b in bursts for p in losses for d in delays]


def links(text: str) -> list[str]:
    names = [x.strip() for x in text.split(",") if x.strip()]
    for n in names:
        if n not in LINKS:
            raise InputError("--links", "", f"unknown link {n!r} (known: {', '.join(LINKS)}; "
                             "the cars have no V2V link)")
    if not names:
        raise InputError("--links", "", "no links")
    return names


def cell_rules(cell: Cell, names: list[str], jitter_ms: float, seed: int) -> list[FaultRule]:
    """The fault rules of a cell: the same delay and loss on every key of every chosen link."""
    burst = None
    loss = cell.loss
    if cell.burst > 1.0 and 0.0 < cell.loss < 1.0:
        # Gilbert-Elliott with a lossless good and a lossy bad state: mean burst 1/p_bg,
        # stationary share of the bad state p_gb / (p_gb + p_bg) = the cell's loss.
        p_bg = 1.0 / cell.burst
        burst = GilbertElliott(p_good_bad=min(1.0, loss * p_bg / (1.0 - loss)), p_bad_good=p_bg)
        loss = 0.0
    if cell.delay_ms == 0.0 and cell.loss == 0.0 and jitter_ms == 0.0:
        return []
    return [FaultRule(key=key, name=f"campaign:{name}:{key}", delay_ms=cell.delay_ms,
                      jitter_ms=jitter_ms, loss=loss, burst=burst, seed=seed + i)
            for name in names for i, key in enumerate(LINKS[name])]


def run(args: argparse.Namespace) -> int:
    setup_logging()
    scenario = load_scenario(args.scenario, args.variant)
    cells = grid(args)
    names = links(args.links)
    shares = _numbers("--penetration", args.penetration, 0.0, 1.0) if args.penetration \
        else None
    seeds = [args.seed + k for k in range(args.runs)]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    entries: list[dict[str, Any]] = []
    try:
        for i, cell in enumerate(cells, 1):
            log.info("cell %d/%d: delay %g ms, loss %g, burst %g on %s", i, len(cells),
                     cell.delay_ms, cell.loss, cell.burst, ",".join(names))
            if shares is None:
                entries.append(run_cell(scenario, cell, names, args, seeds, out))
                continue
            for share in shares:
                log.info("CAV share %g", share)
                entries.append(run_share(scenario, share, cell, names, args, seeds, out))
    except RunFailedError as exc:  # a process died: the campaign cannot go on
        print(f"minicity campaign: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("minicity campaign: interrupted; every process stopped", file=sys.stderr)
        return 130
    report = summarise(scenario, args, names, seeds, entries)
    if shares is not None:
        report["penetration"] = shares
    (out / "campaign.json").write_text(json.dumps(report, indent=2))
    text = table(report)
    (out / "campaign.md").write_text(text + "\n")
    from lab.campaign_plots import heat_maps, share_plot  # matplotlib only when writing

    figures = [share_plot(report, out)] if shares is not None else heat_maps(report, out)
    print(text)
    print(f"\nwrote {out / 'campaign.json'}, {out / 'campaign.md'}, "
          + ", ".join(str(f) for f in figures))
    return 0


def run_cell(scenario: Scenario, cell: Cell, names: list[str], args: argparse.Namespace,
             seeds: list[int], out: Path) -> dict[str, Any]:
    rules = cell_rules(cell, names, args.jitter_ms, args.seed)
    faulty = msgspec.structs.replace(scenario, link_faults=[*scenario.link_faults, *rules])
    cell_dir = out / "cells" / cell.label
    credentials = None
    if args.mode == "hil":  # as `minicity run` does: every process as itself, behind the ACL
        credentials = private_lab(scenario, cell_dir / "logs" / "secure", args.prefix)
    report = experiment(faulty, seeds, cell_dir, args.mode, args.variant, None, args.prefix,
                        plots=False, keep_going=True, credentials=credentials)
    return {"delay_ms": cell.delay_ms, "jitter_ms": args.jitter_ms, "loss": cell.loss,
            "burst": cell.burst, "links": names, "seeds": seeds,
            "summary": report["summary"], "stopped": report.get("stopped", []),
            "dir": str(Path("cells") / cell.label)}


def run_share(scenario: Scenario, share: float, cell: Cell, names: list[str],
              args: argparse.Namespace, seeds: list[int], out: Path) -> dict[str, Any]:
    """One CAV share (under one fault cell): each seed's fleet run on its own."""
    rules = cell_rules(cell, names, args.jitter_ms, args.seed)
    label = f"cav{share:g}-{cell.label}"
    cell_dir = out / "cells" / label
    summaries, stopped, fleets = [], [], {}
    for seed in seeds:
        seed_dir = cell_dir / f"seed{seed}"
        mixed = fleet(scenario, share, seed, seed_dir)
        fleets[str(seed)] = cav_ids(scenario, share, seed)
        faulty = msgspec.structs.replace(mixed, link_faults=[*mixed.link_faults, *rules])
        credentials = None
        if args.mode == "hil":
            credentials = private_lab(mixed, seed_dir / "logs" / "secure", args.prefix)
        report = experiment(faulty, [seed], seed_dir, args.mode, None, None, args.prefix,
                            plots=False, keep_going=True, credentials=credentials)
        summaries.append(report["summary"])
        stopped += report.get("stopped", [])
    return {"share": share, "cavs": fleets, "vehicles": len(scenario.spec.vehicles),
            "delay_ms": cell.delay_ms, "jitter_ms": args.jitter_ms, "loss": cell.loss,
            "burst": cell.burst, "links": names, "seeds": seeds,
            "summary": combine(summaries), "runs": summaries, "stopped": stopped,
            "dir": str(Path("cells") / label)}


def summarise(scenario: Scenario, args: argparse.Namespace, names: list[str],
              seeds: list[int], entries: list[dict[str, Any]]) -> dict[str, Any]:
    """campaign.json: the cells, and each cell's throughput against the fault-free one."""
    clean = next((e for e in entries if e["delay_ms"] == 0 and e["loss"] == 0), None)
    for e in entries:
        e["throughput_loss_pct"] = _throughput_loss(e["summary"], clean["summary"]) \
            if clean else None
        e["safe"] = e["summary"].get("collisions") == 0
    return {"scenario": scenario.name, "variant": args.variant, "mode": args.mode,
            "links": names, "seeds": seeds, "jitter_ms": args.jitter_ms,
            "cells": entries,
            "collisions": sum(e["summary"].get("collisions") or 0 for e in entries),
            "safe": all(e["safe"] for e in entries)}


def _throughput_loss(cell: dict[str, Any], clean: dict[str, Any]) -> float | None:
    """How much less traffic got through than without faults, in %: completed passes times
    their mean zone speed, against the fault-free cell's."""
    if not clean.get("completed") or not clean.get("vavg"):
        return None
    done = (cell.get("completed") or 0) * (cell.get("vavg") or 0.0)
    return 100.0 * (1.0 - done / (clean["completed"] * clean["vavg"]))


def _num(x: Any, spec: str) -> str:
    """A table cell: the number formatted, or "-" where there is none."""
    return "-" if x is None else format(x, spec)


def table(report: dict[str, Any]) -> str:
    if "penetration" in report:
        return share_table(report)

    platoon = any(e["summary"].get("amplification_ratio") is not None
                  for e in report["cells"])  # a platoon's string stability per cell
    head = [f"# {report['scenario']} campaign ({report['mode']}; links "
            f"{', '.join(report['links'])}; seeds {report['seeds']})", "",
            "| delay ms | loss | burst | collisions | min gap m | vmin m/s | vavg m/s | "
            "throughput loss % | stops | completed | exit RMSE % | J m²/s³ | safety stops |"
            + (" amplification |" if platoon else ""),
            "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"
            + ("---:|" if platoon else "")]
    rows = []
    for e in report["cells"]:
        s = e["summary"]
        rows.append(f"| {e['delay_ms']:g} | {e['loss']:g} | {e['burst']:g} | {s['collisions']} | "
                    f"{_num(s['min_gap_m'], '.3f')} | {_num(s['vmin'], '.3f')} | "
                    f"{_num(s['vavg'], '.3f')} | {_num(e['throughput_loss_pct'], '.1f')} | "
                    f"{s['stops']} | {s.get('completed', '-')} | "
                    f"{_num(s['exit_time_rmse_pct'], '.2f')} | "
                    f"{_num(s.get('energy_actual'), '.4f')} | {len(e['stopped'])} |"
                    + (f" {_num(s.get('amplification_ratio'), '.3f')} |" if platoon else ""))
    return "\n".join(head + rows)


def share_table(report: dict[str, Any]) -> str:
    """campaign.md of a penetration study: one row per CAV share (and fault cell)."""
    head = [f"# {report['scenario']} penetration study ({report['mode']}; seeds "
            f"{report['seeds']}; every vehicle's passes)", "",
            "Throughput, travel time, delay and energy are the seeds' means; collisions, stops "
            "and CAVs through their sums; min gap and CAV vmin the least.", "",
            "| CAV share | delay ms | loss | collisions | min gap m | throughput /min | "
            "mean travel s | mean delay s | stops | J m²/s³ | CAV vmin m/s | CAVs through |",
            "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    rows = []
    for e in report["cells"]:
        s = e["summary"]
        rows.append(f"| {e['share']:g} | {e['delay_ms']:g} | {e['loss']:g} | "
                    f"{s['collisions']} | {_num(s['min_gap_m'], '.3f')} | "
                    f"{_num(s.get('throughput_per_min'), '.2f')} | "
                    f"{_num(s.get('mean_travel_time_s'), '.2f')} | "
                    f"{_num(s.get('mean_delay_s'), '.2f')} | {s.get('stops_all', '-')} | "
                    f"{_num(s.get('energy_all_mean'), '.4f')} | {_num(s['vmin'], '.3f')} | "
                    f"{s.get('completed', '-')} |")
    return "\n".join(head + rows)
