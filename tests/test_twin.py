"""The digital twin: a physical car (its own CAN interface, seen by a real mocap protocol) and
virtual ones (emulated) in one hil run.

The physical car's hardware is stood in for by an emulator on a CAN channel of its own (the
lab's car would have socketcan), and the cameras by a NatNet (OptiTrack) server that streams
that car's ground truth to the real `motioncapture` client: every protocol on the physical
car's side is the real one.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from mainframe.scenario import load_scenario
from mainframe.world import World

pytestmark = pytest.mark.hil  # real processes, Zenoh sessions or sockets

HERE = Path(__file__).parent


def test_physical_and_virtual_cars_in_one_run(link_env, tmp_path, monkeypatch):
    monkeypatch.setenv("MINICITY_CAN_DIR", str(tmp_path / "can"))
    link_env.group.env["MINICITY_CAN_DIR"] = str(tmp_path / "can")
    natnet = link_env.group.spawn("natnet", [
        sys.executable, str(HERE / "natnet_server.py"), "--names", "Car01", "--from-truth",
        "car1", "--duration", "120"], expected_exit=False)
    natnet.wait_output('"ready"', 30)
    port = json.loads(natnet.stdout().splitlines()[0])["command_port"]
    scenario = tmp_path / "twin.yaml"
    scenario.write_text(f"""
name: twin
map: merge
duration_s: 40
mocap: {{system: optitrack, hostname: 127.0.0.1, options: {{port_command: {port}}},
        names: {{"1": Car01}}}}
vehicles:
  - {{id: "1", path: main, release_s: 0.0, entry_speed: 0.3, physical: true,
      can_interface: minicity, can_channel: realcar1}}
  - {{id: "4", path: ramp, release_s: 0.5, entry_speed: 0.3}}
""")
    stage = World(load_scenario(str(scenario)), 0).cavs["1"].stage_s
    link_env.spawn("car1-hardware", "emulator", "--car", "1", "--can-channel", "realcar1",
                   "--map", "merge", "--path", "main", "--s", f"{stage:.6f}",
                   expected_exit=False)
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "lab.cli", "run", str(scenario), "--out",
                        str(out), "--connect", link_env.endpoint, "--prefix", link_env.prefix,
                        "--no-plots"], capture_output=True, text=True, timeout=180)
    assert r.returncode == 0, r.stderr[-3000:]
    res = json.loads((out / "results.json").read_text())
    assert res["summary"]["collisions"] == 0 and res["summary"]["completed"] == 2
    cars = {v["id"]: v for v in res["vehicles"]}
    assert cars["1"]["actual_exit_s"] is not None and cars["4"]["actual_exit_s"] is not None
    assert abs(cars["1"]["passes"][0]["exit_error_pct"]) < 2.0
    mocap_cfg = json.loads((out / "logs" / "mocap-run1.json").read_text())
    assert mocap_cfg["source"] == "mixed"
    assert {b["id"]: b["origin"] for b in mocap_cfg["bodies"]} == {"car1": "physical",
                                                                  "car4": "virtual"}
    agent_argv = (out / "logs" / "run1").glob("agent1.err")
    assert list(agent_argv)
