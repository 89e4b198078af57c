"""soak.png: the faults as they came, the cars they stopped, the traffic and the planner
that went on, and every process's memory, on one time axis (minutes)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

LINK_COLORS = {"v2i": "tab:blue", "mocap": "tab:orange", "station": "tab:green"}
KINDS = ("agent", "emulator", "mocap", "mainframe", "recorder", "router", "station")


def plot(report: dict[str, Any], memory: dict[str, list[tuple[float, int, float]]],
         path: Path) -> Path:
    fig, axes = plt.subplots(4, 1, figsize=(11, 9.5), sharex=True,
                             gridspec_kw={"height_ratios": [1.1, 1, 1, 1.3]})
    _faults(axes[0], report["faults"])
    tl = report["timeline"]
    t = [(b["t_s"] + 15.0) / 60.0 for b in tl]
    ax = axes[1]
    ax.bar(t, [b["exits"] for b in tl], width=0.4, color="tab:green", label="zone exits")
    ax.set_ylabel("per 30 s")
    ax2 = ax.twinx()
    ax2.plot(t, [b["cars_stopped"] for b in tl], color="tab:red", lw=1.2,
             label="cars in a safety stop (mean)")
    ax2.set_ylabel("cars stopped", color="tab:red")
    ax2.set_ylim(bottom=0)
    _legend(ax, ax2)
    ax = axes[2]
    ax.bar(t, [b["plans"] for b in tl], width=0.4, color="tab:gray", label="plans")
    ax.set_ylabel("plans per 30 s")
    ax2 = ax.twinx()
    ax2.plot(t, [b["plan_us_median"] for b in tl], "o-", ms=2, color="tab:purple",
             label="planning time, median")
    ax2.plot(t, [b["plan_us_max"] for b in tl], ".", ms=3, color="tab:pink",
             label="planning time, max")
    ax2.set_ylabel("µs")
    ax2.set_ylim(bottom=0)
    _legend(ax, ax2)
    _memory(axes[3], memory)
    axes[3].set_xlabel("minutes after the run's start")
    m = report["messages"]
    fig.suptitle(f"soak of {report['scenario']}: {report['minutes']:g} min, "
                 f"{report['collisions']} collisions, "
                 f"{report['faults_recovered']}/{len(report['faults'])} faults recovered, "
                 f"{m['lost_while_recorder_up']} of {m['published']:,} messages lost "
                 "while the recorder was up")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _faults(ax: Any, faults: list[dict[str, Any]]) -> None:
    """Link faults as spans on their link's row, process faults as marks on theirs."""
    rows = ["v2i", "mocap", "station", "process"]
    marks = 0
    for f in faults:
        a, b = f["at_s"] / 60.0, f["until_s"] / 60.0
        ok = f["recovered_s"] is not None
        if f["kind"] == "link":
            link = f["what"].split(":")[0]
            ax.barh(rows.index(link), b - a, left=a, height=0.6,
                    color=LINK_COLORS.get(link, "gray"), alpha=0.8 if ok else 0.3,
                    edgecolor="none" if ok else "red")
        else:
            ax.plot([a], [rows.index("process")], "v" if ok else "x", ms=7,
                    color="black" if ok else "red")
            ax.annotate(f["what"].split(" for ")[0], (a, rows.index("process")),
                        xytext=(0, -8 - 9 * (marks % 2)), textcoords="offset points",
                        fontsize=6, ha="center", va="top")  # every other one lower
            marks += 1
    used = [r for r in rows if r == "process" or any(
        f["kind"] == "link" and f["what"].startswith(r + ":") for f in faults)]
    ax.set_yticks([rows.index(r) for r in used], used)
    ax.set_ylim(len(rows) + 0.3, -0.6)
    ax.set_title("faults (link rules as spans; process faults as marks; red: not recovered)",
                 fontsize=9)


def _memory(ax: Any, memory: dict[str, list[tuple[float, int, float]]]) -> None:
    """RSS per process, one colour per kind (a restart starts a new line)."""
    colors = dict(zip(KINDS, plt.get_cmap("tab10").colors, strict=False))
    labelled: set[str] = set()
    for name, series in sorted(memory.items()):
        kind = next((k for k in KINDS if name.startswith(k)), "other")
        for pid in dict.fromkeys(p for _, p, _ in series):
            pts = [(t / 60.0, mb) for t, p, mb in series if p == pid]
            ax.plot([x for x, _ in pts], [y for _, y in pts], lw=0.9,
                    color=colors.get(kind, "black"),
                    label=kind if kind not in labelled else None)
            labelled.add(kind)
    ax.set_ylabel("RSS [MB]")
    ax.set_ylim(bottom=0)
    ax.legend(fontsize=7, ncol=4, loc="lower right")


def _legend(ax: Any, ax2: Any) -> None:
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, fontsize=7, loc="upper left")
