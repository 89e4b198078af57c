"""The experiment runner end to end: results contract, acceptance on the paper's roundabout,
sim against hil on one seed, mixed traffic over three seeds, failures handled safely (the
corridor against its baseline, and the delivery: test_sim_vs_hil.py)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest

from helpers import minicity
from lab.runner import experiment
from mainframe.scenario import load_scenario

VEHICLE_KEYS = {"id", "path", "vmin", "vavg", "stops", "planned_exit_s", "actual_exit_s",
                "plan_us"}
SUMMARY_KEYS = {"vmin", "vavg", "exit_time_rmse_pct", "stops", "collisions", "min_gap_m",
                "plan_us_mean", "plan_us_max", "messages_recorded", "duration_s",
                "energy_planned", "energy_actual", "speed_error_max", "u_abs_max"}
TRUTH_KEYS = {"vmin", "vavg", "exit_time_rmse_pct", "speed_error_max", "stops", "collisions",
              "min_gap_m"}
PLANNED_PASS_KEYS = {"planned_exit_s", "actual_exit_s", "energy_planned", "energy_actual",
                     "speed_error_max", "entry_v", "entry_v_achieved"}


def run_scenario(out: Path, *args: str) -> dict:
    r = minicity("run", *args, "--out", str(out))
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads((out / "results.json").read_text())


def check_contract(res: dict, mode: str) -> None:
    assert {"scenario", "mode", "controller", "seed", "vehicles", "summary"} <= res.keys()
    assert res["mode"] == mode
    assert SUMMARY_KEYS <= res["summary"].keys()
    assert res["summary"]["measured_by"] == "mocap"  # as a lab with real cars measures
    assert TRUTH_KEYS == res["summary"]["truth"].keys()
    for v in res["vehicles"]:
        assert VEHICLE_KEYS <= v.keys()
        for p in v["passes"]:
            if "planned_T_s" in p:
                assert PLANNED_PASS_KEYS <= p.keys(), p


def check_roundabout(res: dict) -> None:
    s = res["summary"]
    assert s["collisions"] == 0 and s["stops"] == 0
    assert all(v["vmin"] >= 0.12 for v in res["vehicles"]), [v["vmin"] for v in res["vehicles"]]
    assert s["exit_time_rmse_pct"] <= 2.0 and s["vavg"] >= 0.40
    assert len(res["vehicles"]) == 9 and s["completed"] == 9
    # the car keeps to its plan's speed, within its limits (what it spends: README, Measured)
    assert s["speed_error_max"] <= 0.03, s["speed_error_max"]
    assert s["u_abs_max"] <= 0.45 + 0.05  # umax + 0.05 m/s²
    assert 0.0 < s["energy_planned"] < s["energy_actual"]
    # the cameras agree with the emulators' truth
    t = s["truth"]
    assert t["collisions"] == 0 and t["stops"] == 0
    assert abs(t["vmin"] - s["vmin"]) <= 0.02 and abs(t["vavg"] - s["vavg"]) <= 0.005
    assert abs(t["min_gap_m"] - s["min_gap_m"]) <= 0.01


@pytest.fixture(scope="module")
def roundabout_sim(tmp_path_factory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("sim")
    return out, run_scenario(out, "roundabout", "--mode", "sim", "--runs", "1", "--seed", "3")


def test_sim_roundabout_meets_the_acceptance_and_writes_every_output(roundabout_sim):
    out, res = roundabout_sim
    check_contract(res, "sim")
    check_roundabout(res)
    for name in ("run.mcap", "speed_vs_position.png", "time_vs_position.png", "exit_times.png"):
        assert (out / name).stat().st_size > 10_000, name


@pytest.mark.hil
def test_hil_roundabout_agrees_with_sim_on_the_same_seed(roundabout_sim, tmp_path):
    _, sim = roundabout_sim
    hil = run_scenario(tmp_path, "roundabout", "--runs", "1", "--seed", "3")
    check_contract(hil, "hil")
    check_roundabout(hil)
    assert hil["summary"]["messages_recorded"] > 10_000
    assert abs(hil["summary"]["vavg"] - sim["summary"]["vavg"]) <= 0.02
    for h, s in zip(hil["vehicles"], sim["vehicles"], strict=True):
        assert h["id"] == s["id"]
        travel = s["passes"][0]["planned_T_s"]
        assert abs(h["actual_exit_s"] - s["actual_exit_s"]) <= 0.02 * travel, h["id"]


@pytest.mark.hil
def test_a_physical_car_without_its_bus_fails_fast_with_a_clear_message(tmp_path):
    scenario = tmp_path / "physical.yaml"
    scenario.write_text(
        "map: merge\nmocap: {system: vicon, hostname: 127.0.0.1}\nvehicles:\n"
        "  - {id: '1', path: main, physical: true, can_interface: socketcan,"
        " can_channel: can0}\n"
    )
    t = time.monotonic()
    r = minicity("run", str(scenario), "--out", str(tmp_path / "out"), timeout=60)
    assert r.returncode == 2
    assert time.monotonic() - t < 20
    line = r.stderr.strip().splitlines()[-1]
    assert "car 1 CAN bus" in line and "socketcan:can0" in line and "cannot open" in line


def _runner(tmp_path: Path) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "lab.cli", "run", "merge", "--out", str(tmp_path),
         "--no-plots"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for_processes(runner: subprocess.Popen[str], name: str, timeout_s: float = 60):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        for child in psutil.Process(runner.pid).children(recursive=True):
            try:
                if name in " ".join(child.cmdline()):
                    return child
            except psutil.NoSuchProcess:
                continue
        time.sleep(0.2)
    raise TimeoutError(name)


@pytest.mark.hil
def test_a_crashed_process_is_reported_and_everything_stops(tmp_path):
    runner = _runner(tmp_path)
    try:
        _wait_for_processes(runner, "lab.cli mainframe")
        time.sleep(3.0)
        agent = _wait_for_processes(runner, "agent --car 2")
        family = psutil.Process(runner.pid).children(recursive=True)
        agent.kill()
        _, err = runner.communicate(timeout=60)
    finally:
        runner.kill()
    assert runner.returncode == 1
    assert "agent2 exited with code -9" in err
    time.sleep(1.0)
    assert not [p for p in family if p.is_running() and p.status() != psutil.STATUS_ZOMBIE]


@pytest.mark.hil
def test_ctrl_c_tears_everything_down(tmp_path):
    runner = _runner(tmp_path)
    try:
        _wait_for_processes(runner, "lab.cli mainframe")
        family = psutil.Process(runner.pid).children(recursive=True)
        os.kill(runner.pid, signal.SIGINT)
        runner.communicate(timeout=60)
    finally:
        runner.kill()
    assert runner.returncode == 130
    time.sleep(1.0)
    assert not [p for p in family if p.is_running() and p.status() != psutil.STATUS_ZOMBIE]


def test_mixed_traffic_with_a_scripted_human_over_three_seeds(tmp_path):
    """Issue 7: 0 collisions over 3 seeds; the CAVs keep moving (vmin ≥ 0.05 m/s). In sim:
    the same processes' shells (one seed in hil: test_sim_vs_hil.py)."""
    res = experiment(load_scenario("mixed"), [1, 2, 3], tmp_path, "sim", plots=False)
    assert res["seeds"] == [1, 2, 3] and len(res["runs"]) == 3
    for run in res["runs"]:
        s = run["summary"]
        assert s["collisions"] == 0, run
        assert s["vmin"] >= 0.05, run
    assert {v["id"] for v in res["vehicles"]} == {"1", "2", "5", "7", "8"}  # the CAVs
    sessions = sorted((tmp_path / "logs").glob("session-run*-car*.mcap"))
    assert [p.name for p in sessions] == [f"session-run{k}-car4.mcap" for k in (1, 2, 3)]


def test_two_humans_every_cav_completes_its_pass(tmp_path):
    """Issue 24: with a human crossing P2 twice a lap the CAVs yielded and never got through.
    Planned again from inside the zone, every CAV completes, keeps moving, and no CAV's move
    brings it within the safety gap γ of a human car. Three seeds in sim (hil: one, in
    test_sim_vs_hil.py)."""
    sc = load_scenario("mixed", "two_humans")
    res = experiment(sc, [1, 2, 3], tmp_path, "sim", "two_humans", plots=False)
    for run in res["runs"]:
        s = run["summary"]
        assert s["collisions"] == 0 and s["completed"] == 4, run
        assert s["vmin"] >= 0.05, run
        assert s["human_gap_min_m"] >= sc.safety.gamma, run
    replanned = [p for v in res["vehicles"] for p in v["passes"] if p["replans"]]
    assert replanned and all("planned_exit_s" in p for p in replanned)
