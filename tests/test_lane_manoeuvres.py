"""Lane drops and passing as the coordinator's merges and diverges (ALGORITHM.md §8).

A change of lane is a lane-change connector in a path: where it leaves a lane is a diverge,
where it joins one a merge, both computed from the geometry. Side by side, cars on the two
lanes still touch for a while after a diverge, so a lane is shared until the car ahead is
clear of the other path. Whole runs on the in-process transport (`--mode sim`)."""

from __future__ import annotations

from pathlib import Path

import pytest

from lab.runner import experiment
from mainframe.coordinator import Coordinator, PlanQuery
from mainframe.mapfile import load_map
from mainframe.scenario import load_scenario


def test_a_diverge_knows_where_the_lanes_are_clear_of_each_other() -> None:
    zone = load_map("passing").zones["passing"]
    (div,) = [c for c in zone.conflicts if c.kind == "diverge"]
    assert div.near_i is None and div.near_j is None
    # the connector is 0.15 m (CLEARANCE) from the right lane 0.87 m after it leaves it
    assert div.clear_i == pytest.approx(div.s_i + 0.87, abs=0.01)
    assert div.clear_j == pytest.approx(div.s_j + 0.87, abs=0.01)
    (merge,) = [c for c in zone.conflicts if c.kind == "merge"]
    assert merge.clear_i is None and merge.near_i is not None


def test_the_car_behind_keeps_its_distance_until_the_car_ahead_is_clear() -> None:
    from mainframe.feasibility import Limits
    from mainframe.safety import Safety

    zone = load_map("passing").zones["passing"]
    coord = Coordinator(zone, Limits(0.15, 0.5, -0.45, 0.45), Safety(0.07, 1.0))
    assert coord.plan(PlanQuery("1", "S", 0.0, 0.2, vmax=0.2)).feasible
    request, names = coord.request(PlanQuery("2", "P", 3.5, 0.2))
    (rear,) = request.rear
    div = next(c for c in zone.conflicts_of("P") if c.kind == "diverge")  # S is its j
    assert names["rear:0"] == "rear:1@n1" and rear.until == div.clear_j


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict]:
    out = {}
    for name in ("lane_drop", "passing"):
        for variant in (None, "baseline"):
            key = f"{name}-{variant or 'coordinated'}"
            out[key] = experiment(load_scenario(name, variant), [1],
                                  Path(tmp_path_factory.mktemp(key)), "sim", variant,
                                  plots=False)
    return out


@pytest.mark.parametrize("name", ["lane_drop", "passing"])
def test_coordinated_lane_changes_complete_without_a_stop(runs, name) -> None:
    res = runs[f"{name}-coordinated"]
    s = res["summary"]
    assert s["collisions"] == 0 and s["stops"] == 0, s
    assert s["completed"] == len(res["vehicles"]), s
    assert all(z["stops"] == 0 for z in res["zones"])
    assert {z["kind"] for z in res["zones"]} == {"lane_drop" if name == "lane_drop"
                                                 else "passing"}


def test_the_passing_cav_exits_before_the_slow_one_it_entered_behind(runs) -> None:
    cars = {v["id"]: v["passes"][0] for v in runs["passing-coordinated"]["vehicles"]}
    slow, fast = cars["1"], cars["2"]
    assert fast["entry_s"] > slow["entry_s"]  # it entered behind
    assert fast["actual_exit_s"] < slow["actual_exit_s"]  # and left ahead
    base = {v["id"]: v["passes"][0] for v in runs["passing-baseline"]["vehicles"]}
    assert base["2"]["actual_exit_s"] > base["1"]["actual_exit_s"]  # behind it all the way
    assert runs["passing-baseline"]["summary"]["collisions"] == 0


def test_the_lane_drop_baseline_yields_and_stops(runs) -> None:
    s = runs["lane_drop-baseline"]["summary"]
    assert s["collisions"] == 0 and s["completed"] == 6
    assert s["stops"] > 0  # waiting at the yield line of the ending lane
