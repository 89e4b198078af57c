"""`--mode sim`: every process's own shell in one process on a virtual clock (lab/sim.py).

A run repeats exactly; process faults act on the nodes (kill, stop, restart) and the shells
notice them as in hil; a scenario sim cannot run, or a fault naming no process, is one line
naming the field."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from mcap.reader import make_reader

from driver_station.sessionlog import read_session
from lab.cli import main
from lab.runner import experiment
from mainframe.scenario import load_scenario

HEAD = ("map: roundabout\nlimits: {vmin: 0.15, vmax: 0.5, umin: -0.45, umax: 0.45}\n"
        "safety: {gamma: 0.07, rho: 1.0}\nvehicles:\n"
        "  - {id: '1', path: P2, release_s: 0.0, entry_speed: 0.4}\n"
        "  - {id: '4', path: P3, release_s: 4.16, entry_speed: 0.3}\n"
        "  - {id: '7', path: P1, release_s: 5.955, entry_speed: 0.4}\n")
WALL_TIME = ("plan_us", "plan_us_mean", "plan_us_max")  # measured on the wall clock


def scenario_file(tmp_path: Path, body: str) -> str:
    path = tmp_path / "scenario.yaml"
    path.write_text(HEAD + body)
    return str(path)


def without_wall_time(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: without_wall_time(v) for k, v in value.items() if k not in WALL_TIME}
    if isinstance(value, list):
        return [without_wall_time(v) for v in value]
    return value


def messages(mcap: Path) -> list[tuple[str, int, int, bytes]]:
    """Every message of the log: topic, log time, publish time, and the payload (a zone
    event's compute time, measured on the wall clock, left out)."""
    out = []
    with open(mcap, "rb") as f:
        for _, channel, m in make_reader(f).iter_messages(log_time_order=False):
            data = m.data
            if channel.topic.endswith("/mainframe/events"):
                event = json.loads(data)
                if event.get("plan"):
                    event["plan"].pop("compute_us")
                data = json.dumps(event).encode()
            out.append((channel.topic, m.log_time, m.publish_time, data))
    return out


def test_two_runs_of_one_seed_are_identical(tmp_path):
    scenario = load_scenario("roundabout")
    first = experiment(scenario, [2], tmp_path / "a", "sim", plots=False)
    second = experiment(scenario, [2], tmp_path / "b", "sim", plots=False)
    assert without_wall_time(first) == without_wall_time(second)
    assert first["summary"]["collisions"] == 0 and first["summary"]["completed"] == 9
    a, b = messages(tmp_path / "a" / "run.mcap"), messages(tmp_path / "b" / "run.mcap")
    assert len(a) > 50_000 and a == b


def test_an_agent_restarted_mid_run_is_avoided_then_handed_back(tmp_path):
    path = scenario_file(tmp_path, "  - {id: '2', path: P2, release_s: 3.0, entry_speed: 0.4}\n"
                         "  - {id: '5', path: P3, release_s: 7.16, entry_speed: 0.3}\n"
                         "duration_s: 45\nfaults:\n"
                         "  - {at_s: 7.0, process: agent4, action: restart, for_s: 3.0}\n")
    res = experiment(load_scenario(path), [1], tmp_path / "out", "sim", plots=False)
    (kill, restart) = res["process_faults"]
    assert kill["fault"] == "restart agent4" and restart["fault"] == "restart agent4"
    assert kill["detected_s"] <= 0.5  # liveliness: a killed node's token goes at once
    assert kill["stopped_s"] <= 1.5  # the motor controller's command timeout, then brakes
    s = res["summary"]
    assert s["collisions"] == 0 and s["completed"] == 5, s


def test_a_hung_agent_and_a_killed_bridge_stop_the_cars_safely(tmp_path):
    path = scenario_file(tmp_path, "duration_s: 16\nfaults:\n"
                         "  - {at_s: 6.0, process: agent7, action: stop, for_s: 2.0}\n"
                         "  - {at_s: 9.0, process: mocap, action: kill}\n")
    res = experiment(load_scenario(path), [1], tmp_path / "out", "sim", plots=False)
    hang, _resume, mocap = res["process_faults"]
    assert hang["fault"] == "stop agent7" and mocap["fault"] == "kill mocap"
    assert hang["detected_s"] <= 2.0  # the lease (1 s) runs out: its token goes
    assert hang["stopped_s"] <= 1.6  # no commands: the motor controller's timeout
    assert mocap["stopped_s"] <= 1.0  # every agent's 100 ms pose watchdog, then brakes
    assert res["summary"]["collisions"] == 0


def test_a_killed_mainframe_stops_every_car_within_half_a_second(tmp_path):
    path = scenario_file(tmp_path, "duration_s: 30\nfaults:\n"
                         "  - {at_s: 7.0, process: mainframe, action: kill}\n")
    res = experiment(load_scenario(path), [1], tmp_path / "out", "sim", plots=False)
    (kill,) = res["process_faults"]
    assert kill["stopped_s"] <= 0.5, kill  # the agents see its token go and brake hard
    assert res["summary"]["collisions"] == 0
    assert res["summary"]["duration_s"] < 20  # the run ended soon after, not at 30 s


@pytest.mark.parametrize(("body", "field"), [
    ("  - {id: '9', path: P2, release_s: 9.0, entry_speed: 0.4, physical: true,\n"
     "     can_interface: socketcan, can_channel: can0}\nmocap: {system: vicon}\n",
     "vehicles[3].physical"),
    ("faults:\n  - {key: 'mocap/**', loss: 0.1}\n"
     "  - {at_s: 3.0, process: recorder, action: restart, for_s: 1.0}\n", "faults[1].process"),
])
def test_what_sim_cannot_run_is_one_line_naming_the_file_and_field(tmp_path, capsys, body,
                                                                    field):
    path = scenario_file(tmp_path, body)
    assert main(["run", path, "--mode", "sim", "--out", str(tmp_path / "out")]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert path in line and field in line


def test_a_drone_meets_its_car_in_sim(tmp_path):
    """The drones' emulators and aerial agents on in-process MAVLink, the mainframe's mission
    on the clock."""
    res = experiment(load_scenario("delivery"), [2], tmp_path, "sim", plots=False)
    d = res["delivery"]
    assert d["success"], d
    assert d["rendezvous_error_m"] <= 0.1 and d["wait_s"] >= 0.0 and d["flight_s"] > 0.0
    assert res["summary"]["collisions"] == 0


def test_a_scripted_human_drives_through_its_station_in_sim(tmp_path):
    res = experiment(load_scenario("mixed"), [1], tmp_path, "sim", plots=False)
    s = res["summary"]
    assert s["collisions"] == 0 and s["vmin"] >= 0.05, s
    assert {v["id"] for v in res["vehicles"]} == {"1", "2", "5", "7", "8"}  # the CAVs
    data = read_session(tmp_path / "logs" / "session-run1-car4.mcap")
    assert len(data.commands) > 1000  # 50 Hz while it drove
    assert data.own[-1][1:3] != data.own[0][1:3]  # and the car went where it was driven
