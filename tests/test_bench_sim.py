"""`bench sim`'s contract keys on a small city, and `bench floor`'s accounting of a car-second
(each counted thing priced, the floor their sum, the budget from the fleet and factor)."""

from __future__ import annotations

import json

import pytest

from lab.cli import main

SIM_KEYS = {"cars", "drones", "humans", "sim_s", "wall_s", "realtime_factor",
            "cpu_s_per_car_s", "collisions", "deadline_hit"}
COUNTED = {"clock_calls", "messages_recorded", "can_frames", "physics_steps"}


def bench(capsys: pytest.CaptureFixture[str], *args: str) -> dict:
    assert main(["bench", *args, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_bench_sim_reports_its_contract_keys_and_a_car_seconds_counts(capsys):
    out = bench(capsys, "sim", "--cars", "2", "--drones", "1", "--seconds", "5")
    assert SIM_KEYS <= out.keys(), out
    assert (out["cars"], out["drones"], out["collisions"]) == (2, 1, 0)
    assert out["sim_s"] > 4 and out["realtime_factor"] > 0
    assert out["per_car_s"].keys() == COUNTED and all(v > 0 for v in out["per_car_s"].values())


def test_bench_floor_prices_every_counted_thing_and_sums_them(capsys):
    out = bench(capsys, "floor", "--cars", "1", "--seconds", "5", "--fleet", "40", "--factor", "2")
    floor = out["floor_ms_per_car_s"]
    assert out["per_car_s"].keys() == out["cost_us"].keys() == COUNTED
    assert floor["total"] == pytest.approx(sum(floor[k] for k in COUNTED), abs=0.02)
    for k in COUNTED:
        assert floor[k] == pytest.approx(out["per_car_s"][k] * out["cost_us"][k] / 1000,
                                         rel=0.02, abs=0.01)
    assert out["budget_ms_per_car_s"] == pytest.approx(1000 / 80, abs=0.01)
    assert out["measured_ms_per_car_s"] > floor["total"] > 0


@pytest.mark.parametrize(("args", "option"), [
    (["sim", "--cars", "0"], "--cars"),
    (["sim", "--humans", "3", "--cars", "2"], "--humans"),
    (["floor", "--seconds", "1"], "--seconds"),
    (["floor", "--factor", "0"], "--factor"),
])
def test_bad_arguments_are_one_line_and_exit_2(capsys, args, option):
    assert main(["bench", *args, "--json"]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert option in line
