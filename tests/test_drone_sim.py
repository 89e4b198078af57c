"""The aerial agent's core against the emulated vehicle in lockstep (virtual time): every
message between them is packed to MAVLink bytes and parsed back, nothing else stands between
them. Commands from takeoff to landing on a moving car, refusals, supersession, lost ACKs,
link loss and the autopilot overriding the agent."""

from __future__ import annotations

import math
import random
from collections.abc import Callable

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from drones.agent.core import AerialCore, AgentParams, Result
from drones.agent.mavlink import AgentMavlink
from drones.emulator.autopilot import Autopilot, AutopilotParams
from drones.emulator.dynamics import Drone, DroneParams
from drones.emulator.vehicle import VehicleMavlink
from drones.modes import Mode
from schemas.aerial import DroneCommand, Follow, GoTo, Hold, Land, LandOnCar, Return, TakeOff
from schemas.header import Header
from schemas.vehicle import MocapPose

NS = 1_000_000_000
T0 = 1_800_000_000 * NS
H = Header("test/sim", 0, T0)


def wire(msgs: list[mav.MAVLink_message], sysid: int, compid: int) -> list[mav.MAVLink_message]:
    """Through bytes: pack as (sysid, compid), parse back with a fresh parser."""
    enc = mav.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    out = []
    for m in msgs:
        buf = m.pack(enc)
        enc.seq = (enc.seq + 1) % 256
        parser = mav.MAVLink(None)
        out.extend(parser.parse_buffer(buf) or [])
    return out


class Sim:
    def __init__(self, vision: bool = True, **ap: float | str) -> None:
        self.now = T0
        drone = Drone(DroneParams(), rng=random.Random(1))
        self.vehicle = VehicleMavlink(Autopilot(AutopilotParams(**ap), drone, 3))  # type: ignore[arg-type]
        self.core = AerialCore(AgentParams(drone="3"))
        self.bridge = AgentMavlink(self.core, 3)
        self.vision = vision
        self.rng = random.Random(2)
        self.results: list[Result] = []
        self.car: Callable[[int], tuple[float, float]] | None = None
        self.drop_to_vehicle = 0  # drop this many of the next messages to the vehicle
        self.uplink = self.downlink = True
        self.dropped: list[mav.MAVLink_message] = []
        self.k = 0

    @property
    def drone(self) -> Drone:
        return self.vehicle.ap.drone

    def _flush(self) -> None:
        actions, results = self.core.take()
        self.results += results
        self._to_vehicle(self.bridge.messages(actions, self.now))

    def _to_vehicle(self, msgs: list[mav.MAVLink_message]) -> None:
        for m in wire(msgs, 255, 191):
            if not self.uplink:
                continue
            if self.drop_to_vehicle and m.get_type() == "COMMAND_LONG":
                self.drop_to_vehicle -= 1
                self.dropped.append(m)
                continue
            self.vehicle.receive(m, self.now)

    def pose(self, body: str, x: float, y: float, z: float, yaw: float) -> MocapPose:
        g = self.rng.gauss
        return MocapPose(H, body, self.k, self.now - 5_000_000, x + g(0, 5e-4), y + g(0, 5e-4),
                         z + g(0, 5e-4), 0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))

    def step(self, dt: float = 0.01) -> None:
        self.now += round(dt * NS)
        self.k += 1
        if self.k % 100 == 1:
            self._to_vehicle([self.bridge.heartbeat()])
        d = self.drone
        if self.vision:
            own = self.pose("drone3", d.x, d.y, d.z, d.yaw)
            self.core.on_pose(own)
            vpe = self.bridge.vision(own)
            if vpe is not None:
                self._to_vehicle([vpe])
        if self.car is not None:
            x, y = self.car(self.now)
            self.core.on_pose(self.pose("car2", x, y, 0.05, 0.0))
        self.vehicle.ap.step(dt, self.now)
        for m in wire(self.vehicle.outgoing(self.now), 3, 1):
            if self.downlink:
                self.bridge.receive(m, self.now)
        self._flush()
        if self.k % 2 == 0:
            self.core.step(self.now)
            self._flush()

    def run(self, seconds: float) -> None:
        for _ in range(round(seconds / 0.01)):
            self.step()

    def send(self, cmd: DroneCommand) -> str:
        self.core.on_command(cmd, self.now)
        self._flush()
        return cmd.id

    def outcomes(self, cid: str) -> list[str]:
        return [r.outcome for r in self.results if r.id == cid]

    def final(self, cid: str, timeout_s: float) -> Result:
        for _ in range(round(timeout_s / 0.01)):
            done = [r for r in self.results if r.id == cid and r.outcome != "accepted"]
            if done:
                return done[0]
            self.step()
        raise AssertionError(f"{cid}: {self.outcomes(cid)} after {timeout_s} s")

    def header(self) -> Header:
        return Header("test/sim", self.k, self.now)

    def fly(self, height: float = 1.0) -> None:
        self.run(1.5)  # heartbeats, streams
        r = self.final(self.send(TakeOff(self.header(), "up", height)), 20)
        assert r.outcome == "completed", r


def test_takeoff_goto_and_land_on_a_pad():
    sim = Sim()
    sim.fly(1.0)
    assert sim.outcomes("up") == ["accepted", "completed"]
    assert sim.vehicle.ap.mode == Mode.GUIDED and sim.vehicle.ap.armed
    sim.run(2.0)
    assert sim.drone.z == pytest.approx(1.0, abs=0.03)
    r = sim.final(sim.send(GoTo(sim.header(), "go", 1.0, -0.5, 1.5, yaw=math.pi / 2)), 20)
    assert r.outcome == "completed" and r.error_m is not None and r.error_m <= 0.03
    d = sim.drone
    assert math.dist((d.x, d.y, d.z), (1.0, -0.5, 1.5)) < 0.05
    assert d.yaw == pytest.approx(math.pi / 2, abs=0.05)  # facing north
    r = sim.final(sim.send(Land(sim.header(), "down", 0.2, 0.3)), 30)
    assert r.outcome == "completed" and r.error_m is not None and r.error_m < 0.03, r
    assert not sim.vehicle.ap.armed and sim.drone.z == 0.0
    assert math.hypot(sim.drone.x - 0.2, sim.drone.y - 0.3) < 0.03
    assert 95 <= sim.core.ap.battery_pct < 100 and sim.core.ap.battery_v > 8.0  # it drained


def test_refused_before_acceptance():
    sim = Sim()
    assert sim.send(TakeOff(sim.header(), "early", 1.0))
    assert sim.results[-1].outcome == "refused"
    assert sim.results[-1].reason == "no link to the autopilot"
    sim.run(1.5)
    for cmd, why in ((GoTo(sim.header(), "a", 0, 0, 1), "not flying"),
                     (TakeOff(sim.header(), "b", 9.0), "outside"),
                     (Return(sim.header(), "c"), "not armed")):
        sim.send(cmd)
        assert sim.results[-1].outcome == "refused" and why in sim.results[-1].reason
    sim.fly(0.5)
    for cmd, why in ((GoTo(sim.header(), "d", 0, 0, 0.05), "to go lower, land"),
                     (TakeOff(sim.header(), "e", 1.0), "already flying"),
                     (LandOnCar(sim.header(), "f", "car2", 0, 0, sim.now - 1), "has passed"),
                     (Follow(sim.header(), "g", "drone3"), "itself")):
        sim.send(cmd)
        assert sim.results[-1].outcome == "refused" and why in sim.results[-1].reason
    assert sim.core.refused == 8


def test_the_autopilots_refusal_fails_the_command_with_its_reason():
    sim = Sim(vision=False)  # no mocap: the EKF has no position
    sim.run(1.5)
    r = sim.final(sim.send(TakeOff(sim.header(), "up", 1.0)), 5)
    assert r.outcome == "failed"
    assert r.reason == ("the autopilot refused mode GUIDED (failed): Mode change to GUIDED "
                        "failed: requires position")
    assert not sim.vehicle.ap.armed


def test_a_new_command_cancels_the_running_one():
    sim = Sim()
    sim.fly(1.0)
    far = sim.send(GoTo(sim.header(), "far", 3.0, 0.0, 1.0))
    sim.run(1.0)
    stop = sim.send(Hold(sim.header(), "stop"))
    assert sim.outcomes(far) == ["accepted", "canceled"]
    assert sim.final(stop, 10).outcome == "completed"
    x = sim.drone.x
    sim.run(2.0)
    assert 0.2 < x < 1.5 and abs(sim.drone.x - x) < 0.3  # stopped well short of 3 m


def test_a_lost_command_is_resent_with_a_rising_confirmation():
    sim = Sim()
    sim.run(1.5)
    sim.drop_to_vehicle = 2
    r = sim.final(sim.send(TakeOff(sim.header(), "up", 0.5)), 20)
    assert r.outcome == "completed"
    assert [m.confirmation for m in sim.dropped] == [0, 1]  # the third attempt got through


def test_land_on_a_moving_car():
    sim = Sim()
    sim.fly(0.5)
    meet_at = sim.now + 8 * NS
    speed = 0.3  # [m/s] the car drives along +x through (1.0, 0.5) at meet_at
    sim.car = lambda t: (1.0 + speed * (t - meet_at) / NS, 0.5)
    cid = sim.send(LandOnCar(sim.header(), "meet", "car2", 1.0, 0.5, meet_at))
    r = sim.final(cid, 20)
    assert r.outcome == "completed", r
    assert r.error_m is not None and r.error_m <= 0.05
    assert r.wait_s is not None and r.wait_s > 2.0  # arrived well ahead of the car
    assert r.flight_s is not None and 7.5 < r.flight_s < 9.5  # met at about meet_at
    assert sim.drone.z == pytest.approx(0.5, abs=0.06)  # climbed back after the hand-over
    assert "car2" not in sim.core.wanted_bodies()


def test_missing_a_car_that_never_comes_fails_and_climbs_back():
    sim = Sim()
    sim.fly(0.5)
    meet_at = sim.now + 5 * NS
    sim.car = lambda t: (3.0, 3.0)  # parked far from the rendezvous point
    r = sim.final(sim.send(LandOnCar(sim.header(), "meet", "car2", 0.5, 0.0, meet_at,
                                     window_s=1.0)), 20)
    assert r.outcome == "failed" and "missed car2" in r.reason
    sim.run(3.0)
    assert sim.drone.z == pytest.approx(0.5, abs=0.05)


def test_follow_a_car_at_an_offset():
    sim = Sim()
    sim.fly(0.6)
    start = sim.now
    sim.car = lambda t: (0.2 * (t - start) / NS, 0.0)
    r = sim.final(sim.send(Follow(sim.header(), "f", "car2", dx=-0.3, dz=0.5, duration_s=8)), 15)
    assert r.outcome == "completed"
    car_x = 0.2 * (sim.now - start) / NS
    d = sim.drone
    assert math.dist((d.x, d.y, d.z), (car_x - 0.3, 0.0, 0.55)) < 0.05
    cid = sim.send(Follow(sim.header(), "f2", "car2"))
    sim.run(1.0)
    assert sim.outcomes(cid) == ["accepted"]  # until told otherwise
    sim.car = None  # the car vanishes from mocap
    r = sim.final(cid, 2)
    assert r.outcome == "failed" and "lost car2" in r.reason
    r = sim.final(sim.send(Follow(sim.header(), "f3", "car2")), 2)
    assert r.outcome == "failed" and r.reason == "no pose of car2 on mocap/car2"


def test_return_to_launch():
    sim = Sim()
    sim.fly(0.5)
    sim.final(sim.send(GoTo(sim.header(), "away", 1.0, 1.0, 0.8)), 20)
    r = sim.final(sim.send(Return(sim.header(), "home")), 40)
    assert r.outcome == "completed"
    assert not sim.vehicle.ap.armed and math.hypot(sim.drone.x, sim.drone.y) < 0.05


def test_the_autopilot_overriding_the_agent_fails_the_command():
    sim = Sim()
    sim.fly(1.0)
    cid = sim.send(GoTo(sim.header(), "go", 2.0, 0.0, 1.0))
    sim.run(0.5)
    sim.vehicle.receive(wire([mav.MAVLink_set_mode_message(3, 1, Mode.LAND)], 254, 190)[0],
                        sim.now)  # another ground station
    r = sim.final(cid, 2)
    assert r.outcome == "failed" and r.reason == "the autopilot left GUIDED for LAND"


def test_link_loss_fails_the_command_and_the_autopilot_lands():
    sim = Sim(link_timeout_s=1.0)
    sim.fly(0.5)
    cid = sim.send(GoTo(sim.header(), "go", 2.0, 0.0, 0.5))
    sim.uplink = sim.downlink = False
    r = sim.final(cid, 5)
    assert r.outcome == "failed" and r.reason == "link to the autopilot lost"
    assert not sim.core.link_ok and sim.core.link_losses == 1
    sim.run(5.0)
    assert sim.vehicle.ap.mode == Mode.LAND and not sim.vehicle.ap.armed
    sim.send(TakeOff(sim.header(), "again", 1.0))
    assert sim.results[-1].reason == "no link to the autopilot"
    sim.uplink = sim.downlink = True
    sim.run(1.5)
    assert sim.core.link_ok and sim.core.ap.mode == Mode.LAND
