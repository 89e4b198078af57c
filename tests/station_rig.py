"""Cars for the driver-station tests: an emulator and an agent process per car, one real mocap
bridge process for all of them, driver-station processes, and in the test process a collector
of what they say (ground truth, car status, station status) plus the mainframe's stand-in
(speed references)."""

from __future__ import annotations

import json
import math
import threading
import time
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

from lab.localnet import LocalNet
from minicity.link import Link
from minicity.supervisor import Child
from schemas.keys import REFERENCE, STATION_STATUS, STATUS, TRUTH
from schemas.station import StationStatus
from schemas.vehicle import SpeedRef, TruthPose, VehicleStatus

S = 1_000_000_000  # ns

# A circle of radius 0.8 m with a control zone on a quarter of it, and a 6 m straight.
RING_MAP = """
name: ring
segments:
  circle:   {start: [0.8, 0.0, 90], radius: 0.8, angle: 360}
  straight: {start: [0.0, 3.0, 0], length: 6.0}
paths:
  C: {segments: [circle], closed: true}
  S: {segments: [straight]}
zones:
  north: {paths: {C: {entry: 0.6, length: 1.3}}}
"""


@dataclass
class Car:
    id: str
    emulator: Child
    agent: Child
    truth: list[tuple[int, TruthPose]] = field(default_factory=list)  # receipt ns, truth
    status: list[tuple[int, VehicleStatus]] = field(default_factory=list)

    def speed(self) -> float:
        return self.truth[-1][1].v if self.truth else 0.0

    def speeds(self, t_from_ns: int, t_to_ns: int) -> list[float]:
        return [t.v for rx, t in self.truth if t_from_ns <= rx <= t_to_ns]

    def modes(self, t_from_ns: int, t_to_ns: int) -> set[str]:
        return {s.mode for rx, s in self.status if t_from_ns <= rx <= t_to_ns}

    def distance(self) -> float:
        pts = [(t.x, t.y) for _, t in self.truth]
        return sum(math.dist(a, b) for a, b in zip(pts[::10], pts[10::10], strict=False))


class Cars:
    def __init__(self, net: LocalNet, link: Link, tmp_path: Path) -> None:
        self.net = net
        self.link = link
        self.tmp = tmp_path
        self.map = str(tmp_path / "ring.yaml")
        (tmp_path / "ring.yaml").write_text(RING_MAP)
        self.cars: dict[str, Car] = {}
        self.lock = threading.Lock()
        self.stations: dict[str, list[StationStatus]] = defaultdict(list)
        self.mocap: Child | None = None
        link.subscribe(STATION_STATUS, self._on_station)

    def add(self, car: str, path: str, s: float, station: str | None = None) -> Car:
        emu = self.net.spawn(f"emu{car}", "emulator", "--car", car, "--map", self.map,
                             "--path", path, "--s", str(s), "--seed", car, expected_exit=False)
        agent_args = ["--station", station] if station else []
        agent = self.net.spawn(f"agent{car}", "agent", "--car", car, "--map", self.map,
                               *agent_args, expected_exit=False)
        c = Car(car, emu, agent)
        self.cars[car] = c
        self.link.subscribe(TRUTH, lambda t, c=c: self._append(c.truth, t), body=f"car{car}")
        self.link.subscribe(STATUS, lambda m, c=c: self._append(c.status, m), car=car)
        return c

    def _append(self, into: list, msg: object) -> None:
        with self.lock:
            into.append((time.time_ns(), msg))

    def _on_station(self, st: StationStatus) -> None:
        with self.lock:
            self.stations[st.station].append(st)

    def start(self, timeout_s: float = 30.0) -> None:
        """The mocap bridge for every car added, then wait until everything is alive."""
        bodies = ", ".join(f"{{id: car{c}}}" for c in self.cars)
        cfg = self.tmp / "mocap.yaml"
        cfg.write_text("source: emulated\nrate_hz: 100\nviz: {rate_hz: 0}\n"
                       "emulation: {noise: {position_mm: 0.5, yaw_deg: 0.1}, latency_ms: 2}\n"
                       f"bodies: [{bodies}]\n")
        self.mocap = self.net.spawn("mocap", "mocap", str(cfg), expected_exit=False)
        self.link.ready()
        want = {("mocap", "mocap")} | {(k, c) for c in self.cars for k in ("agent", "emulator")}
        self.wait_alive(want, timeout_s)

    def wait_alive(self, want: set[tuple[str, str]], timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while not want <= self.link.alive():
            for child in self.net.group.children:
                if child.returncode() is not None and not child.expected_exit:
                    raise AssertionError(f"{child.name} exited: {child.stderr_tail()}")
            if time.monotonic() > deadline:
                raise TimeoutError(f"not alive: {want - self.link.alive()}")
            time.sleep(0.05)

    def cruise(self, car: str, path: str, speed: float, valid_s: float = 120.0) -> None:
        pub = self.link.publisher(REFERENCE, car=car)
        pub.wait_matched(5.0)
        now = time.time_ns()
        pub.put(SpeedRef(pub.header(), now, now + int(valid_s * S), path, speed))

    def station(self, name: str, car: str, *args: str) -> Child:
        """`minicity drive` for `car` as station `name`, headless, its session in tmp."""
        return self.net.spawn(f"station-{name}", "drive", "--car", car, "--station", name,
                              "--map", self.map, "--headless",
                              "--session-out", str(self.tmp / f"{name}.mcap"), *args)

    @staticmethod
    def ready_ns(station: Child, timeout_s: float = 30.0) -> int:
        """Wait for the station's ready line; its t0 (the virtual joystick's time zero)."""
        station.wait_output('"ready"', timeout_s)
        for line in station.stdout().splitlines():
            if '"ready"' in line:
                return int(json.loads(line)["t0_ns"])
        raise AssertionError("no ready line")

    def stop_agent(self, car: str) -> dict:
        c = self.cars[car]
        c.agent.popen.terminate()
        self.net.group.wait(c.agent, 20)
        return c.agent.last_json()
