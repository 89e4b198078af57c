"""Process faults on the scenario's schedule (hil): an agent killed and restarted, an agent
hung (SIGSTOP) then resumed, the mocap bridge and the mainframe killed. Every car stays safe;
the mainframe notices through liveliness; the cars stop on their own watchdogs."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.hil  # real processes, Zenoh sessions or sockets

HEAD = ("map: roundabout\nlimits: {vmin: 0.15, vmax: 0.5, umin: -0.45, umax: 0.45}\n"
        "safety: {gamma: 0.07, rho: 1.0}\nvehicles:\n"
        "  - {id: '1', path: P2, release_s: 0.0, entry_speed: 0.4}\n"
        "  - {id: '4', path: P3, release_s: 4.16, entry_speed: 0.3}\n"
        "  - {id: '7', path: P1, release_s: 5.955, entry_speed: 0.4}\n")


def run(tmp_path: Path, body: str, *args: str) -> tuple[subprocess.CompletedProcess[str], dict]:
    scenario = tmp_path / "faults.yaml"
    scenario.write_text(HEAD + body)
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "lab.cli", "run", str(scenario), "--out",
                        str(out), "--no-plots", *args], capture_output=True, text=True,
                       timeout=300)
    res = json.loads((out / "results.json").read_text()) if r.returncode == 0 else {}
    return r, res


def events(out: Path) -> list[dict]:
    from mcap.reader import make_reader

    with open(out / "run.mcap", "rb") as f:
        return [json.loads(m.data) for _, c, m in make_reader(f).iter_messages()
                if c.topic.endswith("/mainframe/events")]


def test_an_agent_killed_mid_zone_is_avoided_then_handed_back(tmp_path):
    r, res = run(tmp_path, "  - {id: '2', path: P2, release_s: 3.0, entry_speed: 0.4}\n"
                 "  - {id: '5', path: P3, release_s: 7.16, entry_speed: 0.3}\n"
                 "duration_s: 45\nfaults:\n"
                 "  - {at_s: 7.0, process: agent4, action: restart, for_s: 3.0}\n")
    assert r.returncode == 0, r.stderr[-3000:]
    (kill, restart) = res["process_faults"]
    assert kill["fault"] == "restart agent4" and restart["fault"] == "restart agent4"
    assert kill["detected_s"] <= 0.5  # liveliness: a killed process's token goes at once
    assert kill["stopped_s"] <= 1.0, kill  # the motor controller's 250 ms timeout, then brakes
    kinds = [(e["kind"], e["vehicle"]) for e in events(tmp_path / "out")]
    assert ("failed", "4") in kinds and ("rejoined", "4") in kinds
    assert kinds.index(("rejoined", "4")) < kinds.index(("done", "4"))
    s = res["summary"]
    assert s["collisions"] == 0 and s["completed"] == 5, s


def test_a_hung_agent_and_a_killed_mocap_bridge_stop_the_cars(tmp_path):
    r, res = run(tmp_path, "duration_s: 16\nfaults:\n"
                 "  - {at_s: 6.0, process: agent4, action: stop, for_s: 3.0}\n"
                 "  - {at_s: 12.0, process: mocap, action: kill}\n")
    assert r.returncode == 0, r.stderr[-3000:]
    hang, _resume, mocap = res["process_faults"]
    assert hang["fault"] == "stop agent4" and mocap["fault"] == "kill mocap"
    assert hang["detected_s"] <= 2.0  # the lease (1 s) runs out: its token goes
    assert hang["stopped_s"] <= 1.0, hang  # no commands: the motor controller's timeout
    assert mocap["stopped_s"] <= 1.0  # every agent's 100 ms pose watchdog, then brakes
    assert res["summary"]["collisions"] == 0


def test_a_killed_mainframe_stops_every_car_within_half_a_second(tmp_path):
    r, res = run(tmp_path, "duration_s: 30\nfaults:\n"
                 "  - {at_s: 7.0, process: mainframe, action: kill}\n")
    assert r.returncode == 0, r.stderr[-3000:]
    (kill,) = res["process_faults"]
    assert kill["stopped_s"] <= 0.5, kill  # the agents see its token go and brake hard
    assert res["summary"]["collisions"] == 0
    assert res["summary"]["duration_s"] < 20  # the run ended soon after, not at 30 s


@pytest.mark.parametrize(("fault", "needle"), [
    ("{at_s: 1, process: agent9, action: kill}", "faults[0].process: 'agent9' is no process"),
    ("{at_s: 1, process: mainframe, action: restart}", "faults[0].action: the mainframe cannot"),
    ("{at_s: 1, process: mocap, action: explode}", "faults[0].action"),
    ("{key: 'mocap/*', loss: 2}", "faults[0].loss"),
])
def test_bad_fault_entries_are_one_line_and_exit_2(tmp_path, fault, needle):
    r, _ = run(tmp_path, f"faults:\n  - {fault}\n")
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], r.stderr


@pytest.mark.parametrize("policy", ["stop", "run_on"])
def test_a_run_whose_recorder_is_gone_stops_unless_told_to_run_on(tmp_path, policy):
    r, res = run(tmp_path, f"duration_s: 12\non_recorder_loss: {policy}\nfaults:\n"
                 "  - {at_s: 5.0, process: recorder, action: kill}\n")
    if policy == "stop":
        assert r.returncode != 0
        assert "the recorder is gone (killed by the scenario's fault)" in r.stderr, r.stderr
        assert "Traceback" not in r.stderr
    else:
        assert r.returncode == 0, r.stderr[-3000:]
        assert "running on unrecorded" in r.stderr
        assert res["summary"]["collisions"] == 0
