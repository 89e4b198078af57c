"""Drone emulators and aerial agents as separate processes, real MAVLink over UDP on 127.0.0.1
between them, real Zenoh to the test process, which stands in for the mocap system (truth →
noisy poses) and for the mainframe (commands through `DroneClient`). Arming rules, takeoff,
go-to, landing and disarming, landing on a moving car, both sides of a link loss, garbage."""

from __future__ import annotations

import json
import math
import os
import random
import socket
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import pytest
from pymavlink import mavutil

from drones.client import DroneClient
from helpers import wait_until
from lab.localnet import LocalNet
from minicity.link import Link, Publisher
from minicity.supervisor import Child
from schemas.keys import DRONE_COMMAND, MOCAP, TRUTH
from schemas.vehicle import MocapPose, TruthPose

pytestmark = pytest.mark.hil  # real processes, Zenoh sessions or sockets

NS = 1_000_000_000


def udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass
class Drone:
    id: str
    port: int
    emulator: Child
    agent: Child
    client: DroneClient
    mocap: Publisher[MocapPose]
    relay: bool = True
    truth: list[TruthPose] = field(default_factory=list)

    def at(self) -> tuple[float, float, float]:
        t = self.truth[-1]
        return t.x, t.y, t.z


class Lab:
    """Drones (emulator + agent each), the mocap stand-in, and moving stand-in cars."""

    def __init__(self, net: LocalNet, link: Link) -> None:
        self.net = net
        self.link = link
        self.drones: dict[str, Drone] = {}
        self.rng = random.Random(1)
        self.lock = threading.Lock()
        self.cars: list[tuple[Publisher[MocapPose], Callable[[float], tuple[float, float]]]] = []
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._cars, daemon=True)

    def add(self, drone: str, *emulator_args: str, agent_args: tuple[str, ...] = ()) -> Drone:
        port = udp_port()
        emu = self.net.spawn(f"emu{drone}", "drone-emulator", "--drone", drone, "--mavlink",
                             f"udpin:127.0.0.1:{port}", "--seed", drone, *emulator_args,
                             expected_exit=False)
        agent = self.net.spawn(f"aerial{drone}", "aerial-agent", "--drone", drone,
                               "--mavlink", f"udpout:127.0.0.1:{port}", *agent_args,
                               expected_exit=False)
        d = Drone(drone, port, emu, agent, DroneClient(self.link, drone),
                  self.link.publisher(MOCAP, body=f"drone{drone}"))
        self.drones[drone] = d
        self.link.subscribe(TRUTH, lambda t, d=d: self._on_truth(d, t), body=f"drone{drone}")
        return d

    def _pose(self, pub: Publisher[MocapPose], body: str, frame: int, capture_ns: int,
              x: float, y: float, z: float, yaw: float) -> None:
        with self.lock:
            g = self.rng.gauss
            x, y, z = x + g(0, 5e-4), y + g(0, 5e-4), z + g(0, 5e-4)
        pub.put(MocapPose(pub.header(), body, frame, capture_ns, x, y, z, 0.0, 0.0,
                          math.sin(yaw / 2), math.cos(yaw / 2)))

    def _on_truth(self, d: Drone, t: TruthPose) -> None:
        d.truth.append(t)
        if d.relay:
            self._pose(d.mocap, f"drone{d.id}", t.header.seq, t.header.stamp_ns, t.x, t.y, t.z,
                       t.yaw)

    def bridge(self, *bodies: str) -> Child:
        """The real mocap bridge (emulated cameras) instead of this process's relay."""
        cfg = self.net.group.log_dir / "mocap.json"
        cfg.write_text(json.dumps({"bodies": [{"id": b} for b in bodies], "viz": {"rate_hz": 0},
                                   "emulation": {"latency_ms": 5.0, "seed": 3}}))
        for d in self.drones.values():
            if f"drone{d.id}" in bodies:
                d.relay = False
        return self.net.spawn("mocap", "mocap", str(cfg), expected_exit=False)

    def car(self, body: str, path: Callable[[float], tuple[float, float]]) -> None:
        """A car on mocap at 100 Hz: (x, y) = path(Unix time [s])."""
        self.cars.append((self.link.publisher(MOCAP, body=body), path))

    def _cars(self) -> None:
        frame = 0
        while not self.stop.wait(0.01):
            now = time.time_ns()
            frame += 1
            for pub, path in self.cars:
                x, y = path(now / NS)
                self._pose(pub, pub.key.rsplit("/", 1)[-1], frame, now, x, y, 0.05, 0.0)

    def ready(self, timeout_s: float = 30.0) -> None:
        self.link.ready()
        self.thread.start()
        for d in self.drones.values():
            d.emulator.wait_output("ready", timeout_s)
            d.agent.wait_output("ready", timeout_s)
        for d in self.drones.values():
            d.client.wait_ready(timeout_s)


@pytest.fixture
def lab(link_env: LocalNet) -> Iterator[Lab]:
    with Link(link_env.config, "test", "lab") as link:
        lab = Lab(link_env, link)
        yield lab
        lab.stop.set()


def test_fly_land_and_meet_a_moving_car(lab: Lab):
    d1 = lab.add("1", agent_args=("--origin", "39.68,-75.75,30"))
    d2 = lab.add("2", "--x", "2.0")
    meet_x, meet_y, speed = 2.5, 0.5, 0.3  # [m], [m/s]: the car drives along +x
    meet_t: list[float] = [math.inf]
    lab.car("car9", lambda t: (meet_x + speed * (t - meet_t[0]), meet_y)
            if math.isfinite(meet_t[0]) else (-5.0, meet_y))
    d1.relay = False  # no mocap for drone 1 yet: its autopilot has no position estimate
    lab.ready()
    c1, c2 = d1.client, d2.client
    r = c1.takeoff(1.0).wait(5)
    assert r.outcome == "failed" and "GUIDED" in r.reason and "requires position" in r.reason
    assert c1.status is not None and not c1.status.armed
    d1.relay = True
    time.sleep(0.3)
    up1, up2 = c1.takeoff(1.0), c2.takeoff(0.5)
    assert up1.wait(20).outcome == "completed" and up2.wait(20).outcome == "completed"
    meet_t[0] = time.time() + 6.0
    meet = c2.land_on_car("car9", meet_x, meet_y, int(meet_t[0] * NS))
    assert wait_until(lambda: abs(d1.at()[2] - 1.0) < 0.05, 3), d1.at()  # settled at 1 m
    go = c1.goto(0.8, 0.4, 1.2)
    r = go.wait(20)
    assert r.outcome == "completed" and r.error_m is not None and r.error_m <= 0.03, r
    assert math.dist(d1.at(), (0.8, 0.4, 1.2)) <= 0.05
    land = c1.land(0.3, 0.4)
    r = meet.wait(20)
    assert r.outcome == "completed", r
    assert r.error_m is not None and r.error_m <= 0.1 and r.wait_s is not None and r.wait_s > 0
    assert r.flight_s is not None and abs(r.flight_s - 6.0) < 1.0
    r = land.wait(20)
    assert r.outcome == "completed", r
    x, y, z = d1.at()
    assert z == 0.0 and math.hypot(x - 0.3, y - 0.4) <= 0.05
    assert wait_until(lambda: c1.status is not None and not c1.status.armed, 2)
    assert c1.status.landed == "on_ground" and c1.status.mode == "LAND"
    assert d2.at()[2] == pytest.approx(0.5, abs=0.06)  # drone 2 climbed back after meeting
    assert c2.land().wait(15).outcome == "completed"
    assert d2.at()[2] == 0.0
    d1.emulator.popen.terminate()
    lab.net.group.wait(d1.emulator, 10)
    assert d1.emulator.last_json()["origin_set"] == 1  # the EKF origin, sent once on link-up


def test_link_loss_on_both_sides_and_garbage(lab: Lab, monkeypatch: pytest.MonkeyPatch):
    d3 = lab.add("3", "--link-timeout", "2")  # twice the heartbeat period: no false alarms
    d4 = lab.add("4")
    lab.bridge("drone3", "drone4").wait_output("ready", 30)  # the whole pose pipeline
    lab.ready()
    # garbage on every input: MAVLink ports of the emulator and of the agent, Zenoh commands
    agent_local = json.loads(d4.agent.stdout().splitlines()[0])["local"].split(":")
    junk = [os.urandom(n) for n in (1, 7, 40, 300, 2000)] + [b"\xfd" + os.urandom(30)] * 5
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for payload in junk * 5:
            s.sendto(payload, ("127.0.0.1", d3.port))
            s.sendto(payload, ("127.0.0.1", d4.port))
            s.sendto(payload, (agent_local[0], int(agent_local[1])))
    pub = lab.link.session.declare_publisher(lab.link.keys.key(DRONE_COMMAND, drone="4"))
    for payload in (b"\x00\xff", b"{}", b'{"type": "goto", "x": 1e999}', b"null", b"[]"):
        pub.put(payload)
    c3, c4 = d3.client, d4.client
    refused = c4.goto(0.0, 0.0, 5.0)
    assert not refused.accepted(2) and "not flying" in refused.reason
    up3, up4 = c3.takeoff(0.5), c4.takeoff(0.5)
    r3, r4 = up3.wait(20), up4.wait(20)
    assert r3.outcome == "completed" and r4.outcome == "completed", (r3, r4)
    assert wait_until(lambda: c4.status is not None and c4.status.bad_commands >= 5, 2)
    assert c4.status.mavlink_bad >= len(junk) * 5
    # the agent of drone 3 dies: its autopilot lands after FS_GCS_TIMEOUT (2 s) and disarms
    d3.agent.popen.kill()
    killed = time.monotonic()
    assert wait_until(lambda: d3.at()[2] == 0.0, 10), d3.at()
    assert time.monotonic() - killed > 2.0  # ≥ 1 s of the timeout left, then 1.7 s down
    monkeypatch.setenv("MAVLINK20", "1")
    mavutil.set_dialect("ardupilotmega")
    gcs = mavutil.mavlink_connection(f"udpout:127.0.0.1:{d3.port}", source_system=255,
                                     source_component=190)
    try:
        deadline = time.monotonic() + 5
        hb = None
        while time.monotonic() < deadline:  # a ground station looks: landed, disarmed, LAND
            gcs.mav.heartbeat_send(6, 8, 0, 0, 4)
            hb = gcs.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5)
            if hb is not None and not hb.base_mode & 128:
                break
        assert hb is not None and not hb.base_mode & 128 and hb.custom_mode == 9
    finally:
        gcs.close()
    # drone 4's emulator dies mid-flight: the agent reports the link lost, the command fails
    go = c4.goto(1.0, 1.0, 0.5)
    assert go.accepted(2)
    d4.emulator.popen.kill()
    r = go.wait(5)
    assert r.outcome == "failed" and r.reason == "link to the autopilot lost"
    assert wait_until(lambda: not c4.status.link_ok, 2)
    assert d4.agent.returncode() is None
    d4.agent.popen.terminate()
    lab.net.group.wait(d4.agent, 10)
    summary = d4.agent.last_json()
    assert summary["mavlink"]["bad"] >= len(junk) * 5 and summary["link_losses"] == 1
    d3.emulator.popen.terminate()
    lab.net.group.wait(d3.emulator, 10)
    assert d3.emulator.last_json()["mavlink"]["bad"] == len(junk) * 5  # and it flew on
