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
