"""Heat maps of a fault campaign: one panel per metric over the delay × loss grid, one figure
per burst length, each cell annotated with its value."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

PANELS = (  # metric, title, colour map (bad is dark)
    ("collisions", "collisions", "Reds"),
    ("min_gap_m", "min gap [m]", "Blues_r"),
    ("vavg", "vavg [m/s]", "Greens_r"),
    ("stops", "stops", "Oranges"),
    ("exit_time_rmse_pct", "exit-time RMSE [%]", "Purples"),
    ("energy_actual", "energy J per pass [m²/s³]", "YlOrBr"),
)


def heat_maps(report: dict[str, Any], out: Path) -> list[Path]:
    cells = report["cells"]
    files = []
    for burst in sorted({c["burst"] for c in cells}):
        mine = [c for c in cells if c["burst"] == burst]
        delays = sorted({c["delay_ms"] for c in mine})
        losses = sorted({c["loss"] for c in mine})
        fig, axes = plt.subplots(1, len(PANELS), figsize=(3.3 * len(PANELS), 3.2),
                                 squeeze=False)
        for ax, (key, title, cmap) in zip(axes[0], PANELS, strict=True):
            grid = np.full((len(losses), len(delays)), np.nan)
            for c in mine:
                value = c["summary"].get(key)
                if value is not None:
                    grid[losses.index(c["loss"]), delays.index(c["delay_ms"])] = value
            ax.imshow(grid, cmap=cmap, origin="lower", aspect="auto")
            for (i, j), value in np.ndenumerate(grid):
                text = "-" if np.isnan(value) else f"{value:.3g}"
                ax.text(j, i, text, ha="center", va="center", fontsize=8,
                        bbox={"facecolor": "white", "alpha": 0.7, "linewidth": 0, "pad": 1.5})
            ax.set_xticks(range(len(delays)), [f"{d:g}" for d in delays])
            ax.set_yticks(range(len(losses)), [f"{p:g}" for p in losses])
            ax.set_xlabel("delay [ms]")
            ax.set_ylabel("loss")
            ax.set_title(title, fontsize=10)
        fig.suptitle(f"{report['scenario']} ({report['mode']}): faults on "
                     f"{', '.join(report['links'])}, burst {burst:g}")
        fig.tight_layout()
        path = out / f"heatmap-burst{burst:g}.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        files.append(path)
    return files


SHARE_PANELS = (  # metric, title, how the seeds make the line: each against the CAV share
    ("throughput_per_min", "throughput [passes/min]", "mean"),
    ("mean_travel_time_s", "mean travel time [s]", "mean"),
    ("stops_all", "stops in zones per run", "mean"),
    ("energy_all_mean", "energy J per pass [m²/s³]", "mean"),
    ("min_gap_m", "min gap [m], least of the seeds", "min"),
    ("collisions", "collisions, all seeds", "sum"),
)
_OF_SEEDS = {"mean": lambda v: sum(v) / len(v), "min": min, "sum": sum}


def share_plot(report: dict[str, Any], out: Path) -> Path:
    """penetration.png: each metric against the CAV share, one line per fault cell (the
    seeds' mean, least or sum, as titled), every seed's value a dot."""
    cells = report["cells"]
    faults = sorted({(c["delay_ms"], c["loss"], c["burst"]) for c in cells})
    fig, axes = plt.subplots(2, 3, figsize=(12.5, 6.6), squeeze=False)
    for ax, (key, title, how) in zip(axes.flat, SHARE_PANELS, strict=True):
        for delay, loss, burst in faults:
            mine = sorted((c for c in cells if (c["delay_ms"], c["loss"], c["burst"])
                           == (delay, loss, burst)), key=lambda c: c["share"])
            label = "no faults" if delay == loss == 0 else f"{delay:g} ms, loss {loss:g}"
            runs = {c["share"]: [r[key] for r in c["runs"] if r.get(key) is not None]
                    for c in mine}
            xs = [x for x, v in runs.items() if v]
            line = ax.plot(xs, [_OF_SEEDS[how](runs[x]) for x in xs], "o-", label=label)[0]
            for x in xs:
                ax.scatter([x] * len(runs[x]), runs[x], s=10, alpha=0.35,
                           color=line.get_color())
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("CAV share")
        ax.set_xlim(-0.05, 1.05)
        ax.grid(alpha=0.3)
        if key in ("collisions", "stops_all"):  # counts: from 0, whole numbers
            ax.set_ylim(-0.5, max(2.0, ax.get_ylim()[1]))
            ax.yaxis.get_major_locator().set_params(integer=True)
    if len(faults) > 1:
        axes[0][0].legend(fontsize=8)
    fig.suptitle(f"{report['scenario']}: every vehicle against the CAV share "
                 f"({report['mode']}, seeds {report['seeds']}; each seed a dot)")
    fig.tight_layout()
    path = out / "penetration.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
