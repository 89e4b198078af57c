"""Every shipped scenario in both modes on one seed: sim (every shell in one process on the
virtual clock) agrees with hil (every shell its own process over Zenoh) — per vehicle, exit
time within 2 % of its travel time, vavg within 0.02 m/s (a baseline's four-way stop: the run
as a whole). (The roundabout's own comparison, with the paper's acceptance, is in
test_runner.py.)"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from helpers import minicity
from lab.runner import experiment
from mainframe.scenario import load_scenario

pytestmark = pytest.mark.hil  # real processes, Zenoh sessions or sockets

SCENARIOS = [("corridor", None, 1), ("intersection", None, 1), ("merge", None, 1),
             ("delivery", None, 2), ("mixed", None, 1), ("corridor", "baseline", 1)]


def hil(out: Path, name: str, variant: str | None, seed: int) -> dict[str, Any]:
    args = ("--variant", variant) if variant else ()
    r = minicity("run", name, *args, "--runs", "1", "--seed", str(seed), "--no-plots",
                 "--out", str(out))
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads((out / "results.json").read_text())


@pytest.mark.parametrize(("name", "variant", "seed"), SCENARIOS,
                         ids=[f"{n}-{v or 'default'}" for n, v, _ in SCENARIOS])
def test_sim_agrees_with_hil(tmp_path, name, variant, seed):
    sim = experiment(load_scenario(name, variant), [seed], tmp_path / "sim", "sim",
                     variant=variant, plots=False)
    real = hil(tmp_path / "hil", name, variant, seed)
    for res in (sim, real):
        assert res["summary"]["collisions"] == 0, res["mode"]
    assert sim["summary"]["completed"] == real["summary"]["completed"]
    if sim["controller"] == "baseline":
        # A four-way stop lets go whoever stopped first, by the millisecond: two hil runs of
        # one seed differ by up to 1.5 s per car (measured). The run as a whole agrees.
        def mean_exit(res: dict[str, Any]) -> float:
            exits = [v["actual_exit_s"] for v in res["vehicles"] if v["actual_exit_s"]]
            return sum(exits) / len(exits)

        assert abs(mean_exit(sim) - mean_exit(real)) <= 0.02 * mean_exit(real)
        assert abs(sim["summary"]["vavg"] - real["summary"]["vavg"]) <= 0.02
        return
    for h, s in zip(real["vehicles"], sim["vehicles"], strict=True):
        assert h["id"] == s["id"]
        if s["actual_exit_s"] is None or h["actual_exit_s"] is None:
            assert s["actual_exit_s"] == h["actual_exit_s"], h["id"]  # neither got through
            continue
        first = s["passes"][0]
        travel = first.get("planned_T_s") or s["actual_exit_s"] - first["entry_s"]
        assert abs(h["actual_exit_s"] - s["actual_exit_s"]) <= 0.02 * travel, (
            h["id"], h["actual_exit_s"], s["actual_exit_s"], travel)
        assert abs(h["vavg"] - s["vavg"]) <= 0.02, (h["id"], h["vavg"], s["vavg"])
