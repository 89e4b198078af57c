"""Fault campaigns: a delay × loss grid over a scenario, each cell a scored run, heat maps and
a table; bad grids refused with one line."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from helpers import minicity
from lab.campaign import Cell, cell_rules

CELL_KEYS = {"delay_ms", "loss", "burst", "links", "seeds", "summary", "stopped",
             "throughput_loss_pct", "safe", "dir"}


def test_burst_cells_keep_the_mean_loss_and_the_burst_length():
    rules = cell_rules(Cell(50.0, 0.2, 4.0), ["v2i"], 0.0, 7)
    assert [r.key for r in rules] == ["vehicle/*/reference", "vehicle/*/status"]
    ge = rules[0].burst
    assert ge is not None and rules[0].loss == 0.0 and rules[0].delay_ms == 50.0
    assert ge.p_bad_good == pytest.approx(0.25)
    assert ge.p_good_bad / (ge.p_good_bad + ge.p_bad_good) == pytest.approx(0.2)
    assert cell_rules(Cell(0.0, 0.0, 1.0), ["v2i", "mocap"], 0.0, 7) == []
    assert {r.key for r in cell_rules(Cell(0.0, 0.1, 1.0), ["mocap"], 0.0, 7)} == {"mocap/*",
                                                                         "scene/*"}


@pytest.mark.hil
def test_sim_campaign_over_delay_and_loss_is_safe_and_reports_every_cell(tmp_path):
    out = tmp_path / "camp"
    r = minicity("campaign", "roundabout", "--mode", "sim", "--delay-ms", "0,50,150",
                 "--loss", "0,0.3", "--links", "v2i,mocap", "--out", str(out), timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    report = json.loads((out / "campaign.json").read_text())
    assert report["safe"] and report["collisions"] == 0
    cells = {(c["delay_ms"], c["loss"]): c for c in report["cells"]}
    assert len(cells) == 6
    for c in cells.values():
        assert CELL_KEYS <= c.keys()
        assert c["summary"]["collisions"] == 0
        assert (out / c["dir"] / "results.json").exists() and (out / c["dir"] / "run.mcap").exists()
    # Through 50 ms and 30 % loss on both links the cars still get through at full speed.
    for key in [(0.0, 0.0), (50.0, 0.0), (0.0, 0.3), (50.0, 0.3)]:
        s = cells[key]["summary"]
        assert s["completed"] == 9 and s["stops"] == 0, (key, s)
        assert abs(cells[key]["throughput_loss_pct"]) < 2.0 and s["exit_time_rmse_pct"] < 1.0
    # 150 ms of mocap delay is beyond the agents' 100 ms pose watchdog: every car stays put.
    for loss in (0.0, 0.3):
        c = cells[(150.0, loss)]
        assert c["summary"]["completed"] == 0 and c["throughput_loss_pct"] == 100.0
    assert (out / "heatmap-burst1.png").stat().st_size > 10_000
    table = (out / "campaign.md").read_text()
    assert table.count("\n| ") == 7 and "throughput loss %" in table


@pytest.mark.hil
def test_hil_campaign_cell_with_v2i_delay_and_burst_loss(tmp_path):
    """Real processes: 150 ms and 20 % loss in bursts of 3 on references and status."""
    scenario = tmp_path / "three.yaml"
    scenario.write_text(
        "name: three\nmap: roundabout\nduration_s: 30\n"
        "limits: {vmin: 0.15, vmax: 0.5, umin: -0.45, umax: 0.45}\n"
        "safety: {gamma: 0.07, rho: 1.0}\n"
        "vehicles:\n"
        "  - {id: '1', path: P2, release_s: 0.0, entry_speed: 0.4}\n"
        "  - {id: '4', path: P3, release_s: 4.16, entry_speed: 0.3}\n"
        "  - {id: '7', path: P1, release_s: 5.955, entry_speed: 0.4}\n")
    out = tmp_path / "camp"
    r = minicity("campaign", str(scenario), "--mode", "hil", "--delay-ms", "150",
                 "--loss", "0.2", "--burst", "3", "--links", "v2i", "--out", str(out), timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    (cell,) = json.loads((out / "campaign.json").read_text())["cells"]
    s = cell["summary"]
    assert s["collisions"] == 0 and s["completed"] == 3 and not cell["stopped"], cell
    assert s["exit_time_rmse_pct"] < 2.0
    assert cell["throughput_loss_pct"] is None  # no fault-free cell to compare with


@pytest.mark.parametrize(("args", "needle"), [
    (["--delay-ms", "0,x"], "--delay-ms: expected comma-separated numbers"),
    (["--loss", "1.5"], "--loss: 1.5 is outside [0, 1]"),
    (["--links", "v2v"], "--links: unknown link 'v2v'"),
    (["--burst", "0.5"], "--burst: 0.5 is outside"),
])
@pytest.mark.hil
def test_bad_grids_are_one_line_and_exit_2(tmp_path: Path, args, needle):
    r = minicity("campaign", "roundabout", "--out", str(tmp_path), *args, timeout=60)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], r.stderr
