"""`minicity run … --mode sim`: every part of a run stepped in lockstep on a virtual clock.

The same cores as in `hil` — CAV mode machines, coordinators and planner, baselines, the agents'
onboard cores, the motor/servo/body emulators, the mocap camera model — in one process, faster
than real time. They talk through the same messages (references are built and encoded as in
the mainframe, commands become the same CAN frames), through the scenario's fault rules (each
receiver its own, as in the link; delays on the virtual clock), and the log is the same kind of
MCAP file, so one results module reads both modes.
"""

from __future__ import annotations

import heapq
import itertools
import math
import random
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

from mainframe.cav import NS, STEP_GAP_NS, Event
from mainframe.messages import event_message, reference_message
from mainframe.scenario import Scenario
from mainframe.world import World
from minicity.faults import FaultChannel, FaultEngine, rule_under
from minicity.geometry import quaternion_yaw
from minicity.mcaplog import McapLog
from mocap_bridge.camera import EmulatedCamera, TruthState, follow_truth
from mocap_bridge.config import Emulation, Noise
from mocap_bridge.scene import SceneBuilder
from schemas import codec
from schemas.header import Header
from schemas.keys import MOCAP, REFERENCE, RUN_CONTROL, SCENE, TRUTH, ZONE_EVENT
from schemas.mainframe import RunControl
from schemas.vehicle import MocapPose, MocapScene, Reference, TruthPose
from vehicle_agent.body import Body
from vehicle_agent.hardware import TRUTH_HZ, VirtualCar
from vehicle_agent.onboard import AgentCore, command_frames, take_frame
from vehicle_agent.step_rule import CONTROL_HZ, StepRule

PHYSICS_DT_NS = 5_000_000  # 200 Hz
CONTROL_RULE = StepRule(round(NS / CONTROL_HZ))  # the agents' own
TRUTH_PERIOD_NS = round(NS / TRUTH_HZ)  # as the emulators publish it
BASELINE_PERIOD_NS = 50_000_000
SCENE_PERIOD_NS = 50_000_000  # the bridge's 20 Hz scene
EPOCH_NS = 1_800_000_000 * NS  # the virtual clock's t = 0 (a fixed date: runs repeat exactly)


@dataclass(slots=True)
class SimCar:
    id: str
    body: str
    hardware: VirtualCar
    agent: AgentCore
    last_control_ns: int = 0
    last_cav_ns: int = 0
    counter: int = 0


class Sim:
    """One run of a scenario, logged to `log`; `run()` returns the mainframe's events."""

    def __init__(self, scenario: Scenario, seed: int, log: McapLog, run: int = 1,
                 epoch_ns: int = EPOCH_NS) -> None:
        self.scenario = scenario
        self.seed = seed
        self.run_number = run
        self.epoch_ns = epoch_ns
        self.keys = log.keys
        lead = 2.0  # [s] before the first start, so the agents know their poses
        self.world = World(scenario, epoch_ns)
        self.t0 = epoch_ns + int((self.world.first_start_s - lead) * NS)
        self.cars: dict[str, SimCar] = {}
        road = scenario.road
        for cav in self.world.cavs.values():
            pose = road.paths[cav.path_id].pose(cav.stage_s)
            body = Body(x=pose.x, y=pose.y, yaw=pose.heading,
                        rng=random.Random(f"body:{seed}:{cav.id}"))
            self.cars[cav.id] = SimCar(cav.id, f"car{cav.id}", VirtualCar(body=body),
                                       AgentCore(road, cav.id))
        m = scenario.spec.mocap
        emu = Emulation(noise=Noise(m.noise_mm, m.noise_deg), latency_ms=m.latency_ms, seed=seed)
        self.camera = EmulatedCamera([c.body for c in self.cars.values()], m.rate_hz, emu,
                                     self.t0)
        self._truth: dict[str, TruthState] = {}
        self.log = log
        self._seq = 0
        self._logged: dict[str, int] = {}
        self._rules = [rule_under(r, self.keys.prefix) for r in scenario.link_faults]
        self._engines: dict[str, FaultEngine] = {}
        self._channels: dict[tuple[str, str], FaultChannel] = {}
        self._due: list[tuple[int, int, Callable[..., None], tuple[object, ...]]] = []
        self._order = itertools.count()
        self._others = self.world.others()
        self._scene = SceneBuilder()

    def _header(self, source: str, now_ns: int) -> Header:
        self._seq += 1
        return Header(source, self._seq, now_ns)

    def run(self) -> list[Event]:
        """Step until every CAV is done (and 2 s more) or the scenario's duration is up."""
        end = self.epoch_ns + int(self.scenario.spec.duration_s * NS)
        now = self.t0
        next_truth = now
        next_baseline = now
        next_scene = now
        done_at: int | None = None
        self._control_message("start", now)
        while now < end:
            now += PHYSICS_DT_NS
            t_s = now / NS
            for car in self.cars.values():
                hw = car.hardware
                hw.step(PHYSICS_DT_NS / NS, t_s)
                for frame in hw.due_frames(t_s):
                    take_frame(car.agent, frame, hw.params.vesc_id, now)
            if now >= next_truth:
                next_truth += TRUTH_PERIOD_NS
                self._publish_truth(now)
            if self.world.baselines and now >= next_baseline:
                next_baseline += BASELINE_PERIOD_NS
                self.world.step_baselines()
            for obs in self.camera.step(now, self._truth):
                self._scene.add(obs)
                car = self.cars[obs.body.removeprefix("car")]
                msg = MocapPose(self._header("mocap/sim", now), car.body, obs.frame,
                                obs.capture_ns, obs.x, obs.y, obs.z, obs.qx, obs.qy, obs.qz,
                                obs.qw)
                key = self.keys.key(MOCAP, body=car.body)
                self._send(f"agent/{car.id}", key, now, self._agent_pose, car, msg)
                self._send("mainframe/main", key, now, self._mainframe_pose, car, msg)
            if now >= next_scene and self._scene.latest:
                next_scene += SCENE_PERIOD_NS
                self._publish_scene(now)
            while self._due and self._due[0][0] <= now:
                _, _, fn, args = heapq.heappop(self._due)
                fn(now, *args)
            for car in self.cars.values():  # the agents' deadline steps (no pose)
                if now >= CONTROL_RULE.deadline(car.last_control_ns, self.t0):
                    self._control(car, now)
            self._log_events(now)
            if done_at is None and self.world.done():
                done_at = now
            if done_at is not None and now - done_at > 2 * NS:
                break
        self._control_message("stop", now)
        return [e for c in self.world.cavs.values() for e in c.events]

    # --- message passing, through the scenario's fault rules -------------------------------
    def _send(self, node: str, key: str, now: int, fn: Callable[..., None], *args: object) -> None:
        """Deliver to `node` now, later or never, as the fault rules for it say."""
        channel = self._channels.get((node, key))
        if channel is None:
            engine = self._engines.setdefault(node, FaultEngine(node, self._rules, self.epoch_ns))
            channel = self._channels[(node, key)] = engine.channel(f"sim:{key}", "receive")
        delays = channel.decide(key, now)
        for d in (0.0,) if delays is None else delays:
            if d <= 0.0:
                fn(now, *args)
            else:
                heapq.heappush(self._due, (now + int(d * NS), next(self._order), fn, args))

    def _agent_pose(self, now: int, car: SimCar, msg: MocapPose) -> None:
        car.agent.on_pose(msg)
        if CONTROL_RULE.on_pose(now, car.last_control_ns):
            self._control(car, now)

    def _mainframe_pose(self, now: int, car: SimCar, msg: MocapPose) -> None:
        cav = self.world.cavs[car.id]
        cav.on_pose(msg.x, msg.y, quaternion_yaw(msg.qx, msg.qy, msg.qz, msg.qw), msg.capture_ns)
        if now - car.last_cav_ns < STEP_GAP_NS:
            return  # as the mainframe's CAV thread: at most one step per period
        car.last_cav_ns = now
        ref = cav.step(now, self._others)
        if ref is not None:
            out = reference_message(ref, self._header("mainframe/sim", now), now)
            key = self.keys.key(REFERENCE, car=car.id)
            self.log.write(key, codec.encode(out), now)
            self._send(f"agent/{car.id}", key, now, self._agent_reference, car, out)

    def _publish_scene(self, now: int) -> None:
        """Every body at once, to every agent's emergency brake (as the bridge does)."""
        msg = self._scene.message(self._header("mocap/sim", now))
        key = self.keys.key(SCENE, bridge="mocap")
        self.log.write(key, codec.encode(msg), now)
        for car in self.cars.values():
            self._send(f"agent/{car.id}", key, now, self._agent_scene, car, msg)

    def _agent_scene(self, now: int, car: SimCar, msg: MocapScene) -> None:
        car.agent.on_scene(msg)

    def _agent_reference(self, now: int, car: SimCar, msg: Reference) -> None:
        car.agent.on_reference(msg)

    def _control_message(self, command: Literal["start", "stop"], now: int) -> None:
        msg = RunControl(self._header("runner/sim", now), command, self.run_number, self.seed,
                         self.epoch_ns)
        self.log.write(self.keys.key(RUN_CONTROL), codec.encode(msg), now)

    def _log_events(self, now: int) -> None:
        for cav in self.world.cavs.values():
            while len(cav.events) > self._logged.get(cav.id, 0):
                event = cav.events[self._logged.get(cav.id, 0)]
                self._logged[cav.id] = self._logged.get(cav.id, 0) + 1
                msg = event_message(event, self._header("mainframe/sim", now), cav.path_id,
                                    self.epoch_ns)
                self.log.write(self.keys.key(ZONE_EVENT), codec.encode(msg), now)

    def _control(self, car: SimCar, now: int) -> None:
        car.last_control_ns = now
        car.counter += 1
        cmd = car.agent.step(now)
        for frame in command_frames(cmd, car.hardware.params.vesc_id, car.counter):
            car.hardware.receive(frame, now / NS)

    def _publish_truth(self, now: int) -> None:
        for car in self.cars.values():
            b = car.hardware.body
            self._truth[car.body] = follow_truth(self._truth.get(car.body), b.x, b.y, 0.0,
                                                 b.yaw, b.v, now)
            msg = TruthPose(self._header(f"emulator/{car.id}", now), car.body, b.x, b.y,
                            math.remainder(b.yaw, math.tau), v=b.v)
            self.log.write(self.keys.key(TRUTH, body=car.body), codec.encode(msg), now)
