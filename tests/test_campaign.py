"""Fault campaigns: a delay × loss grid over a scenario, each cell a scored run, heat maps and
a table; bad grids refused with one line."""

from __future__ import annotations

import json
from pathlib import Path

import msgspec
import pytest

from helpers import minicity
from lab.campaign import Cell, cell_rules
from lab.penetration import cav_ids, fleet
from mainframe.scenario import load_scenario
from minicity.errors import InputError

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
    (["--links", "v2x"], "--links: unknown link 'v2x'"),
    (["--burst", "0.5"], "--burst: 0.5 is outside"),
    (["--penetration", "1,1.5"], "--penetration: 1.5 is outside [0, 1]"),
])
@pytest.mark.hil
def test_bad_grids_are_one_line_and_exit_2(tmp_path: Path, args, needle):
    r = minicity("campaign", "roundabout", "--out", str(tmp_path), *args, timeout=60)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], r.stderr


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_the_cav_shares_nest_and_are_drawn_per_seed(seed: int):
    sc = load_scenario("roundabout")
    fleets = {share: set(cav_ids(sc, share, seed)) for share in (1.0, 0.8, 0.6, 0.4, 0.2, 0.0)}
    assert [len(f) for f in fleets.values()] == [9, 7, 5, 4, 2, 0]  # round(share × 9)
    assert fleets[0.2] <= fleets[0.4] <= fleets[0.6] <= fleets[0.8] <= fleets[1.0]
    assert cav_ids(sc, 0.4, seed) == cav_ids(sc, 0.4, seed)
    assert len({tuple(cav_ids(sc, 0.4, k)) for k in (1, 2, 3)}) > 1  # each seed its own


def test_a_fleet_is_a_scenario_file_of_its_own(tmp_path):
    sc = load_scenario("mixed", "two_humans")
    mixed = fleet(sc, 0.5, 4, tmp_path)
    assert mixed.source == str(tmp_path / "scenario.yaml") and mixed.name == "mixed"
    humans = {v.id for v in mixed.spec.vehicles if v.human}
    assert humans == {v.id for v in sc.spec.vehicles} - set(cav_ids(sc, 0.5, 4))
    assert len(humans) == 3 and mixed.spec.variants == {}
    assert [v.release_s for v in mixed.spec.vehicles] == [v.release_s for v in sc.spec.vehicles]


def test_a_fleet_with_a_physical_car_is_refused(tmp_path):
    sc = load_scenario("roundabout")
    first = msgspec.structs.replace(sc.spec.vehicles[0], physical=True)
    real = msgspec.structs.replace(sc, spec=msgspec.structs.replace(
        sc.spec, vehicles=[first, *sc.spec.vehicles[1:]]))
    with pytest.raises(InputError, match=r"vehicles\[0\]\.physical"):
        fleet(real, 0.5, 1, tmp_path)


@pytest.mark.hil
def test_a_penetration_study_in_sim_scores_every_share(tmp_path):
    out = tmp_path / "pen"
    r = minicity("campaign", "mixed", "--penetration", "1,0.5", "--seeds", "2", "--mode", "sim",
                 "--out", str(out), timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    report = json.loads((out / "campaign.json").read_text())
    assert report["penetration"] == [1.0, 0.5] and report["seeds"] == [1, 2]
    assert report["safe"] and report["collisions"] == 0
    for cell in report["cells"]:
        s = cell["summary"]
        assert cell["delay_ms"] == 0 and cell["loss"] == 0  # no faults unless asked
        assert s["collisions"] == 0 and s["throughput_per_min"] > 0
        assert s["mean_travel_time_s"] > 0 and s["energy_all_mean"] > 0
        assert len(cell["runs"]) == 2 and set(cell["cavs"]) == {"1", "2"}
        for seed in ("1", "2"):
            assert len(cell["cavs"][seed]) == round(cell["share"] * 6)
            assert (out / cell["dir"] / f"seed{seed}" / "scenario.yaml").exists()
    full, half = report["cells"]
    assert full["summary"]["completed"] == 2 * 6 and half["summary"]["completed"] == 2 * 3
    assert (out / "penetration.png").stat().st_size > 20_000
    assert (out / "campaign.md").read_text().count("\n| ") == 3
