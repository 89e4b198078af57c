"""The real-system source across processes: the real `motioncapture` library (its mock
backend, and its OptiTrack client against a loopback NatNet server written here), read in
the bridge's reader process; and the mixed digital twin."""

from __future__ import annotations

import math
import os
import signal
import sys
from pathlib import Path

import psutil
import pytest
from mocap_helpers import Collector, gaps, write

from helpers import wait_until
from minicity.geometry import quaternion_yaw
from minicity.link import Link
from mocap_bridge.truthgen import circle_pose

pytestmark = pytest.mark.hil  # real processes, Zenoh sessions or sockets

NATNET_SERVER = str(Path(__file__).with_name("natnet_server.py"))
MOCK_BODIES = "Car07(1,2,0,1,0,0,0);Drone1(-1,0.5,1.2,0.7071068,0,0,0.7071068);Ghost(0,0,0,1,0,0,0)"


def readers(pid: int) -> list[psutil.Process]:
    return [p for p in psutil.Process(pid).children() if "mocap_bridge.reader" in p.cmdline()]


def test_mock_backend_end_to_end_and_a_clean_stop(link_env, tmp_path):
    cfg = write(tmp_path, f"""
source: motioncapture
system:
  type: mock
  options: {{rigid_bodies: "{MOCK_BODIES}", frequency: 100}}
bodies: [{{id: car7, name: Car07}}, {{id: drone1, name: Drone1, max_speed: 3}}]
""")
    with Link(link_env.config, "test", "watch") as link:
        seen = Collector(link)
        bridge = link_env.spawn("bridge", "mocap", cfg, expected_exit=False)
        bridge.wait_output("ready")
        assert wait_until(lambda: len(seen.poses["car7"]) >= 200, 15)
        (reader,) = readers(bridge.pid)
        bridge.popen.send_signal(signal.SIGTERM)
        assert link_env.group.wait(bridge, 15) == 0, bridge.stderr_tail()
        assert not reader.is_running() or reader.status() == psutil.STATUS_ZOMBIE
    summary = bridge.last_json()
    car, drone = seen.poses["car7"], seen.poses["drone1"]
    for _, m in car:
        assert (m.x, m.y, m.z, m.qw) == pytest.approx((1.0, 2.0, 0.0, 1.0), abs=1e-6)
        assert m.origin == "real" and m.tracked
    for _, m in drone:
        assert (m.x, m.y, m.z) == pytest.approx((-1.0, 0.5, 1.2), abs=1e-6)
        assert quaternion_yaw(m.qx, m.qy, m.qz, m.qw) == pytest.approx(math.pi / 2, abs=1e-5)
    frames = [m.frame for _, m in car]
    assert frames == list(range(frames[0], frames[0] + len(frames)))  # one per library frame
    rate = len(car) / ((car[-1][0] - car[0][0]) * 1e-9)
    assert 70 < rate < 105  # the mock sleeps 10 ms per frame
    assert summary["source"] == "motioncapture" and summary["connected"]
    assert summary["system"]["unknown_names"] == summary["system"]["frames"]  # Ghost, each frame
    assert summary["system"]["starts"] == 1 and summary["system"]["restarts"] == 0
    assert {b.body: b.origin for b in seen.health[-1].bodies} == {"car7": "real", "drone1": "real"}


def test_a_killed_bridge_takes_its_reader_with_it(link_env, tmp_path):
    cfg = write(tmp_path, f"""
source: motioncapture
system: {{type: mock, options: {{rigid_bodies: "{MOCK_BODIES}"}}}}
bodies: [{{id: car7, name: Car07}}]
""")
    bridge = link_env.spawn("bridge", "mocap", cfg, expected_exit=False)
    bridge.wait_output("ready")
    (reader,) = readers(bridge.pid)
    os.kill(bridge.pid, signal.SIGKILL)
    bridge.popen.wait()
    assert wait_until(lambda: not reader.is_running(), 5)


def test_natnet_loopback_end_to_end_after_a_reader_restart(link_env, tmp_path):
    from natnet_server import free_udp_port

    port = free_udp_port()
    cfg = write(tmp_path, f"""
source: motioncapture
system:
  type: optitrack
  hostname: 127.0.0.1
  options: {{port_command: {port}}}
  connect_timeout_s: 0.8
  restart_delay_s: 0.1
bodies: [{{id: car7, name: Car07, max_speed: 1.0}}, {{id: car8, name: Car08, max_speed: 1.0}}]
""")
    with Link(link_env.config, "test", "watch") as link:
        seen = Collector(link)
        bridge = link_env.spawn("bridge", "mocap", cfg, "--duration", "6")
        bridge.wait_output("ready")
        # No server yet: the library's connect waits forever; the bridge replaces the reader.
        assert wait_until(
            lambda: seen.health and seen.health[-1].system.get("restarts", 0) >= 1, 10
        )
        assert not seen.health[-1].connected and not seen.poses
        server = link_env.group.spawn("natnet", [
            sys.executable, NATNET_SERVER, "--command-port", str(port),
            "--names", "Car07,Car08,Ghost", "--untracked-every", "7", "--duration", "30",
        ], expected_exit=False)
        assert wait_until(lambda: len(seen.poses["car8"]) >= 150, 15), bridge.stderr_tail()
        assert link_env.group.wait(bridge, 30) == 0, bridge.stderr_tail()
    summary = bridge.last_json()
    assert summary["connected"] and summary["system"]["restarts"] >= 1
    assert summary["system"]["unknown_names"] > 0  # Ghost
    for body, i in (("car7", 0), ("car8", 1)):
        got = seen.poses[body]
        for _, m in got:
            assert m.origin == "real"
            x, y, yaw, _ = circle_pose(i, m.capture_ns * 1e-9)
            assert math.hypot(m.x - x, m.y - y) < 0.01, (body, m)  # stamped on receipt
            assert m.z == pytest.approx(0.1 * i, abs=1e-6)
            q_yaw = quaternion_yaw(m.qx, m.qy, m.qz, m.qw)
            assert abs(math.remainder(q_yaw - yaw, 2 * math.pi)) < 0.05
        rate = len(got) / ((got[-1][0] - got[0][0]) * 1e-9)
        assert 60 < rate < 110, (body, rate)
    # Car07 is untracked in every 7th frame: the library leaves it out, so its stream has
    # gaps that Car08's does not.
    car7_gaps = gaps([m.frame for _, m in seen.poses["car7"]])
    car8_gaps = gaps([m.frame for _, m in seen.poses["car8"]])
    assert len(car7_gaps) > len(car8_gaps) + 10
    assert server.returncode() is None  # it was still streaming: a real protocol peer


def test_mixed_merges_real_and_virtual_bodies(link_env, tmp_path):
    cfg = write(tmp_path, f"""
source: mixed
system: {{type: mock, options: {{rigid_bodies: "{MOCK_BODIES}"}}}}
emulation: {{latency_ms: 5}}
bodies:
  - {{id: car7, name: Car07, origin: physical}}
  - {{id: car0, origin: virtual}}
  - {{id: car1, origin: virtual}}
""")
    with Link(link_env.config, "test", "watch") as link:
        seen = Collector(link)
        truth = link_env.group.spawn("truth", [
            sys.executable, "-m", "mocap_bridge.truthgen", "--bodies", "2", "--rate", "100",
            "--duration", "30",
        ])
        truth.wait_output("ready")
        bridge = link_env.spawn("bridge", "mocap", cfg, "--duration", "2.5")
        assert link_env.group.wait(bridge, 30) == 0, bridge.stderr_tail()
    origins = {body: {m.origin for _, m in got} for body, got in seen.poses.items()}
    assert origins == {"car7": {"real"}, "car0": {"virtual"}, "car1": {"virtual"}}
    for got in seen.poses.values():
        assert len(got) > 150
    x, y, _, _ = circle_pose(1, seen.poses["car1"][-1][1].capture_ns * 1e-9)
    assert math.hypot(seen.poses["car1"][-1][1].x - x, seen.poses["car1"][-1][1].y - y) < 0.005
    summary = bridge.last_json()
    assert summary["source"] == "mixed" and summary["connected"]
    assert {b: h["origin"] for b, h in summary["bodies"].items()} == {
        "car7": "real", "car0": "virtual", "car1": "virtual",
    }
    assert summary["truth"]["received"] > 0 and summary["system"]["frames"] > 0
