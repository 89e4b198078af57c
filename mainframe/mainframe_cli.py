"""`minicity mainframe SCENARIO`: the mainframe process.

The shell around `World`, event-driven on its clock: each CAV's shell (`CavShell`) runs on a
lane of its own — in hil a thread per CAV, as in the lab; in sim the virtual clock's calls —
takes that car's mocap poses, runs its mode machine and publishes its reference (a
human-driven car's only tracks it: its occupancy of the zones ahead, which the CAVs plan
around). Each zone's coordinator answers plan requests as a queryable (`coord/<zone>/plan`),
so a CAV's own computer could ask it directly — the CAV shells ask it the same way. The
baselines step at 20 Hz; the safety monitor watches ground truth (emulation) or mocap poses,
the agents' tracking errors and pose ages, and stops the run with an e-stop when it must. The
run starts when the runner says so (`admin/run`), which fixes the run's epoch.
"""

from __future__ import annotations

import argparse
import functools
import logging
import os
import threading
from collections import Counter
from contextlib import ExitStack
from typing import Literal

from drones.client import DroneClient
from mainframe.cav import NS, STEP_GAP_NS, STEP_PERIOD_NS, CavCore, Event, Others
from mainframe.coordinator import PlanAnswer, PlanQuery
from mainframe.map_scene import map_scene
from mainframe.messages import answer_message, event_message, reference_message
from mainframe.mission import STEP_NS as MISSION_STEP_NS
from mainframe.mission import Mission
from mainframe.monitor import SafetyMonitor
from mainframe.scenario import Scenario, load_scenario
from mainframe.world import World
from minicity.clock import Lane, Timer
from minicity.clock_offsets import ClockFilter
from minicity.config import LinkConfig, add_link_args, downsampled, link_config
from minicity.errors import LinkError
from minicity.geometry import quaternion_yaw
from minicity.host import Host
from minicity.link import Link, Publisher
from minicity.shell import setup_logging, stop_event
from schemas import codec
from schemas.foxglove import SceneUpdate
from schemas.keys import (
    ESTOP,
    MAINFRAME_STATUS,
    MOCAP,
    PLAN,
    REFERENCE,
    RUN_CONTROL,
    STATUS,
    TRUTH,
    VIZ_SCENE,
    ZONE_EVENT,
    Keys,
)
from schemas.mainframe import MainframeStatus, PlanAnswerMsg, PlanQueryMsg, RunControl, ZoneEvent
from schemas.vehicle import EStop, MocapPose, Reference, TruthPose, VehicleStatus

log = logging.getLogger("minicity.mainframe")
POSE_STALE_NS = 500_000_000  # no pose for this long: stop renewing the car's reference
TICK_NS = 50_000_000  # a car's shell looks at what does not wait for its poses at 20 Hz
MONITOR_PERIOD_S = 0.05
MONITOR_PERIOD_NS = round(MONITOR_PERIOD_S * NS)
STATUS_PERIOD_NS = 500_000_000
MAP_SCENE_PERIOD_NS = 5 * NS  # the map again for a viewer that joins late
BASELINE_PERIOD_NS = 50_000_000
CLOCK_PERIOD_S = 0.25
CLOCK_PERIOD_NS = round(CLOCK_PERIOD_S * NS)
HUMAN_PERIOD_NS = 50_000_000  # a human car's occupancy is updated at 20 Hz
FUTURE_POSE_NS = 100_000_000  # a pose captured further ahead than this is not believed
PLAN_WINDOW_NS = (-10 * 1_000_000_000, 24 * 3600 * 1_000_000_000)  # t0 from the run's start


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", help="scenario name or file")
    parser.add_argument("--variant", help="one of the scenario's named variants")
    parser.add_argument("--truth", action="store_true",
                        help="safety monitor on emulator ground truth (default: mocap)")
    add_link_args(parser)


class Mainframe:
    """The mainframe's shell: subscriptions and queryables at once; at the run's start a
    `CavShell` per car on a lane of its own (a thread in hil, as in the lab), the safety
    monitor, status, host clocks and baselines on the clock."""

    def __init__(self, scenario: Scenario, link: Link, use_truth: bool) -> None:
        self.scenario = scenario
        self.link = link
        self.clock = link.clock
        self.use_truth = use_truth
        self.physical = {v.id for v in scenario.spec.vehicles if v.physical}  # no truth for them
        self.world: World | None = None
        self.run = 0
        self.lock = threading.Lock()
        self.started = threading.Event()
        self.stop_run = threading.Event()
        self.finished = threading.Event()  # the run stopped: status sent, timers cancelled
        self.stopped_reason = ""
        self.plans = 0
        self.monitor = SafetyMonitor()
        self.cavs: dict[str, CavShell] = {}
        self._timers: list[Timer] = []
        self._clock_timer: Timer | None = None  # the next clock reading (one at a time)
        self._lanes: list[Lane] = []
        self.clients = {d.id: DroneClient(link, d.id) for d in scenario.spec.drones}
        self.missions: list[Mission] = []
        self._next_status_ns = 0
        self._clocks = ClockFilter(window=8)
        self.events: Publisher[ZoneEvent] = link.publisher(ZONE_EVENT)
        self.status: Publisher[MainframeStatus] = link.publisher(MAINFRAME_STATUS)
        self.estop: Publisher[EStop] = link.publisher(ESTOP)
        # the map as Foxglove draws it, in every run.mcap and for a viewer that joins late
        self.map_scene: Publisher[SceneUpdate] = link.publisher(VIZ_SCENE, name="map")
        self._map_bytes = codec.encode(map_scene(scenario.road, link.clock.now_ns()))
        self._next_map_ns = 0
        self.refs: dict[str, Publisher[Reference]] = {
            v.id: link.publisher(REFERENCE, car=v.id) for v in scenario.spec.vehicles}
        for zid in scenario.road.zones:
            link.serve(PLAN, functools.partial(self._serve_plan, zid), zone=zid)
        for v in scenario.spec.vehicles:
            link.subscribe(MOCAP, functools.partial(self._on_pose, v.id), body=f"car{v.id}")
        link.subscribe(RUN_CONTROL, self._on_run)
        link.subscribe(STATUS, self._on_status)
        if use_truth:  # the cars' (a drone over a car is not a collision)
            for v in scenario.spec.vehicles:
                link.subscribe(TRUTH, self._on_truth, body=f"car{v.id}")
        link.watch_alive(self._on_alive, kind="agent")

    # --- inputs -------------------------------------------------------------------------
    def _on_run(self, msg: RunControl) -> None:
        with self.lock:
            if msg.command == "start" and not self.started.is_set():
                self.world = World(self.scenario, msg.epoch_ns)
                self.run = msg.run
                self.started.set()
                log.info("run %d: epoch %.3f s from now", msg.run,
                         (msg.epoch_ns - self.clock.now_ns()) / NS)
                self._begin(self.world)
            elif msg.command == "stop":
                self.stop_run.set()

    def _on_pose(self, car: str, pose: MocapPose) -> None:
        shell = self.cavs.get(car)
        if shell is not None:
            shell.lane.submit(shell.on_pose, pose)

    def _on_status(self, msg: VehicleStatus) -> None:
        world = self.world
        if msg.mode == "manual" and world is not None and msg.car in world.cavs:
            world.cavs[msg.car].manual = True  # its shell hands it over to human tracking
        if msg.mode == "auto":
            self.monitor.on_tracking(msg.car, msg.lateral_error, self.clock.now_ns())
        cav = world.cavs.get(msg.car) if world is not None else None
        if cav is not None and cav.agent_gone and not cav.agent_back and \
                msg.header.stamp_ns > cav.gone_ns:
            self._on_alive("agent", msg.car, True)  # it speaks: its token's return was lost

    def _on_alive(self, kind: str, car: str, alive: bool) -> None:
        """An agent's liveliness token came or went (killed: at once; hung: after its lease);
        the car's shell acts on it. A status from the agent, sent after it was seen gone, is
        as good as its token back: when this process's own session was lost (hung past its
        lease), every token went and not every one came back (6 of 9 in a soak)."""
        world = self.world
        cav = world.cavs.get(car) if world is not None else None
        if cav is None or cav.mode in ("human", "parked"):
            return
        if not alive:
            log.warning("car %s: its agent is gone", car)
            cav.gone_ns = self.clock.now_ns()
            cav.agent_gone = True
        elif cav.mode == "failed":
            log.warning("car %s: its agent is back", car)
            cav.agent_back = True
        else:  # back before its shell saw it gone (or before its start): nothing happened
            cav.agent_gone = False

    def _on_truth(self, msg: TruthPose) -> None:
        self.monitor.on_pose(msg.body.removeprefix("car"), msg.header.stamp_ns, msg.x, msg.y,
                             msg.yaw)

    def _serve_plan(self, zone: str, q: PlanQueryMsg) -> PlanAnswerMsg:
        """The queryable of one zone's coordinator."""
        world = self.world
        if world is None:
            return PlanAnswerMsg(q.vehicle, q.path, False, q.t0_ns, 0, 0, 0, 0, 0, "no run",
                                 "no run has started")
        cav = world.cavs.get(q.vehicle)
        if cav is None or cav.path_id != q.path:  # a stranger would hold its path forever
            return PlanAnswerMsg(q.vehicle, q.path, False, q.t0_ns, 0, 0, 0, 0, 0, "vehicle",
                                 f"no vehicle {q.vehicle} on path {q.path} in this run")
        if q.path not in world.coordinators[zone].zone.paths:
            return PlanAnswerMsg(q.vehicle, q.path, False, q.t0_ns, 0, 0, 0, 0, 0, "path",
                                 f"path {q.path} does not pass through zone {zone}")
        since = q.t0_ns - world.epoch_ns  # an entry decades off would hold the zone, or overflow
        if not PLAN_WINDOW_NS[0] <= since <= PLAN_WINDOW_NS[1]:
            return PlanAnswerMsg(q.vehicle, q.path, False, q.t0_ns, 0, 0, 0, 0, 0, "time",
                                 f"entry {since / NS:.0f} s from the run's start is outside "
                                 "−10 s … 24 h")
        length_s = world.coordinators[zone].zone.paths[q.path].length
        if q.s0 >= length_s:
            return PlanAnswerMsg(q.vehicle, q.path, False, q.t0_ns, 0, 0, 0, 0, 0, "s0",
                                 f"s0 = {q.s0} m is past the exit of zone {zone} "
                                 f"({length_s:.3f} m on {q.path})")
        seen = None
        if q.seen_ns is not None and q.seen_s is not None:
            seen = ((q.seen_ns - world.epoch_ns) / NS, q.seen_s)
        answer, us = world.plan(zone, PlanQuery(q.vehicle, q.path,
                                                (q.t0_ns - world.epoch_ns) / NS, q.v0, q.length,
                                                q.s0, seen, q.vmax))
        with self.lock:
            self.plans += 1
        return answer_message(answer, world.epoch_ns, us)

    def plan_over_link(self, zone: str, query: PlanQuery) -> tuple[PlanAnswer, float]:
        """A CAV asks its zone's coordinator through the link, as a CAV's own computer would."""
        assert self.world is not None
        epoch = self.world.epoch_ns
        seen = query.seen
        msg = PlanQueryMsg(query.vehicle, query.path, epoch + round(query.t0 * NS), query.v0,
                           query.length, query.s0,
                           None if seen is None else epoch + round(seen[0] * NS),
                           None if seen is None else seen[1], query.vmax)
        try:
            a = self.link.request_one(PLAN, msg, timeout_s=0.5, zone=zone)
        except LinkError as exc:
            return PlanAnswer(query.vehicle, query.path, False, query.t0, 0, 0, 0, 0, 0,
                              "link", str(exc)), 0.0
        return PlanAnswer(a.vehicle, a.path, a.feasible, (a.t0_ns - epoch) / NS,
                          (a.tf_ns - epoch) / NS, a.a, a.b, a.c, a.d, a.binding,
                          a.reason), a.compute_us

    def take_pose(self, car: CavCore, pose: MocapPose) -> bool:
        """A car's mocap pose into its core, and to the safety monitor where no ground truth
        stands in (a physical car, or a run without --truth); False if not believed."""
        now = self.clock.now_ns()
        if pose.capture_ns > now + FUTURE_POSE_NS:  # a forged or broken clock
            self.link.ratelog.warning("future-pose", "car %s: pose captured %.3f s in the "
                                      "future dropped", car.id, (pose.capture_ns - now) / NS)
            return False
        yaw = quaternion_yaw(pose.qx, pose.qy, pose.qz, pose.qw)
        car.on_pose(pose.x, pose.y, yaw, pose.capture_ns)
        if not self.use_truth or car.id in self.physical:
            self.monitor.on_pose(car.id, pose.capture_ns, pose.x, pose.y, yaw)
        return True

    def log_events(self, cav: CavCore, logged: int) -> int:
        assert self.world is not None
        while logged < len(cav.events):
            event = cav.events[logged]
            logged += 1
            self.events.put(event_message(event, self.events.header(), cav.path_id,
                                          self.world.epoch_ns))
        return logged

    # --- the run ------------------------------------------------------------------------
    def _begin(self, world: World) -> None:
        """Every car's shell on its lane, and the periodic work, on the clock (a run started
        again on the same process, as a test does, ends the one before)."""
        self._halt()
        clock = self.clock
        others = world.others(self.plan_over_link)
        for i, (cid, cav) in enumerate(world.cavs.items()):
            lane = clock.lane(f"cav-{cid}")
            self._lanes.append(lane)
            shell = CavShell(self, cav, others, lane)
            self.cavs[cid] = shell
            # staggered, so that the cars' idle steps do not all come at once
            first = clock.now_ns() + (i * TICK_NS) // max(1, len(world.cavs))
            self._timers.append(clock.every(TICK_NS, shell.maybe_tick, first_ns=first))
        if world.baselines:
            lane = clock.lane("baselines")
            self._lanes.append(lane)
            self._timers.append(clock.every(BASELINE_PERIOD_NS, lane.submit,
                                            world.step_baselines))
        clocks = clock.lane("clocks")  # a reading waits for its answers: not on the clock
        self._lanes.append(clocks)
        clocks.submit(self._read_clocks, clocks)
        self._timers.append(clock.every(MONITOR_PERIOD_NS, self._supervise))
        if self.clients:
            self.missions = [Mission(d, self.clients[d.id], world.cavs.get(d.deliver_to)
                                     if d.deliver_to else None, clock.now_ns())
                             for d in self.scenario.spec.drones]
            lane = clock.lane("missions")
            self._lanes.append(lane)
            self._timers.append(clock.every(MISSION_STEP_NS, lane.submit, self._step_missions,
                                            first_ns=clock.now_ns()))

    def _supervise(self) -> None:
        """The safety monitor at 20 Hz, status at 2 Hz, until the run ends."""
        world = self.world
        assert world is not None
        now = self.clock.now_ns()
        reason = self.monitor.check(now, list(world.cavs)) if now >= world.epoch_ns else None
        if reason and not self.stopped_reason:
            self.stopped_reason = reason
            log.error("safety monitor: %s: e-stop", reason)
            for _ in range(3):
                self.estop.put(EStop(self.estop.header(), True, reason))
            self.stop_run.set()
        if now >= self._next_status_ns or self.stop_run.is_set():
            self._next_status_ns = now + STATUS_PERIOD_NS
            self._publish_status(now)
        if now >= self._next_map_ns:
            self._next_map_ns = now + MAP_SCENE_PERIOD_NS
            self.map_scene.put_bytes(self._map_bytes)
        if self.stop_run.is_set():
            self.end()

    def end(self) -> None:
        """The run is over: no more periodic work, lanes closed; safe to call twice."""
        self.stop_run.set()
        self._halt()
        self.finished.set()

    def _halt(self) -> None:
        for t in [*self._timers, self._clock_timer]:
            if t is not None:
                t.cancel()
        for lane in self._lanes:
            lane.close()
        self._timers, self._lanes = [], []

    def _read_clocks(self, lane: Lane) -> None:
        """Every host's clock offset at 4 Hz into the safety monitor: per host the best
        exchange of the last 2 s (`minicity.clock_offsets.ClockFilter`)."""
        if self.stop_run.is_set():
            return
        begun = self.clock.now_ns()
        best = self._clocks.add(self.link.clocks(timeout_s=CLOCK_PERIOD_S))
        now = self.clock.now_ns()
        for host, c in best.items():
            self.monitor.on_clock(host, c.offset_ns, now)
        self._clock_timer = self.clock.call_at(max(now, begun + CLOCK_PERIOD_NS), lane.submit,
                                               self._read_clocks, lane)

    # --- deliveries ---------------------------------------------------------------------
    def _step_missions(self) -> None:
        now = self.clock.now_ns()
        for m in self.missions:
            if m.state != "done":
                m.step(now)

    def _publish_status(self, now: int) -> None:
        world = self.world
        assert world is not None
        modes = Counter(c.mode for c in world.cavs.values())
        done, total = world.progress()
        zones = Counter(c.zone.zone for c in world.cavs.values()
                        if c.zone is not None and c.mode in ("zone", "baseline"))
        with self.lock:
            plans = self.plans
        self.status.put(MainframeStatus(
            self.status.header(), self.run, (now - world.epoch_ns) / NS, dict(modes),
            dict(zones), plans, done, total,
            stopped=bool(self.stopped_reason), reason=self.stopped_reason,
            clock_offsets_ms={h: round(ms, 3) for h, ms in self.monitor.clock_ms.items()}))


class CavShell:
    """One car as the mainframe drives it, called on its lane: a pose steps its mode machine
    (at most one step per period: the poses between are taken, not stepped on) and sends what
    it says; the tick every `TICK_NS` does what does not wait for a pose — a station's
    takeover, an agent gone or back, a step when poses stop (until `POSE_STALE_NS`: then the
    car stops on its own, its agent's watchdog having stopped it already), its events."""

    def __init__(self, mf: Mainframe, cav: CavCore, others: Others, lane: Lane) -> None:
        self.mf = mf
        self.cav = cav
        self.others = others
        self.lane = lane
        self.clock = mf.clock
        self.pub = mf.refs[cav.id]
        self.state: Literal["auto", "human", "failed"] = "human" if cav.mode == "human" \
            else "auto"
        self._logged = 0
        self._last_pose = 0
        self._last_step = 0
        self._last_track = 0

    def on_pose(self, pose: MocapPose) -> None:
        if self.mf.stop_run.is_set() or not self.mf.take_pose(self.cav, pose):
            return
        now = self.clock.now_ns()
        self._last_pose = now
        if self.state != "auto":
            self._track(now)
        elif not self._handover(now) and now - self._last_step >= STEP_GAP_NS:
            self._step(now)

    def maybe_tick(self) -> None:
        """From the clock: hand the tick to the car's lane only when it has work (in hil each
        hand-off wakes a thread; while poses come, there is none)."""
        cav, now = self.cav, self.clock.now_ns()
        if (self.state != "auto" or cav.manual or cav.agent_gone or self._logged < len(cav.events)
                or (now - self._last_step >= TICK_NS and now - self._last_pose < POSE_STALE_NS)):
            self.lane.submit(self.tick)

    def tick(self) -> None:
        if self.mf.stop_run.is_set():
            return
        now = self.clock.now_ns()
        if self.state == "failed" and (self.cav.agent_back or not self.cav.agent_gone):
            self.mf.world.hand_back(self.cav, now)  # type: ignore[union-attr]
            self.state = "auto"
            log.warning("car %s: handed back (%s)", self.cav.id, self.cav.mode)
        if self.state == "auto" and not self._handover(now) and \
                now - self._last_step >= TICK_NS and now - self._last_pose < POSE_STALE_NS:
            self._step(now)
        self._logged = self.mf.log_events(self.cav, self._logged)

    def _handover(self, now: int) -> bool:
        """A station took the car, or its agent is gone: the car is tracked from now on."""
        cav, world = self.cav, self.mf.world
        assert world is not None
        if cav.manual:  # a human drives it for the rest of the run
            log.warning("car %s is driven from its station: tracked as a human car", cav.id)
            world.take_over(cav)
            self.state = "human"
        elif cav.agent_gone and cav.mode != "staged":
            # nothing is sent to it; it is an obstacle the others plan around until its agent
            # is back, then it is handed back from where it stands
            cav.events.append(Event("failed", cav.id, cav.zone.zone if cav.zone else "", now,
                                    cav.v))
            world.take_over(cav, "failed")
            self.state = "failed"
        else:
            return False
        self._logged = self.mf.log_events(cav, self._logged)
        return True

    def _step(self, now: int) -> None:
        self._last_step = now
        ref = self.cav.step(now, self.others)
        if ref is not None:
            self.pub.put(reference_message(ref, self.pub.header(), now))
        self._logged = self.mf.log_events(self.cav, self._logged)

    def _track(self, now: int) -> None:
        """A human-driven or failed car: an occupant of the zones ahead, updated at most every
        `HUMAN_PERIOD_NS`; it is sent nothing."""
        if now - self._last_track >= HUMAN_PERIOD_NS:
            self._last_track = now
            self.mf.world.track(self.cav)  # type: ignore[union-attr]


def receive_rates(cfg: LinkConfig, scenario: Scenario, truth: bool) -> LinkConfig:
    """Poses at most as often as a CAV thread steps (its 50 Hz, with room for jitter) and
    ground truth as often as the safety monitor looks (20 Hz): Zenoh drops the rest of each
    car's 100 Hz streams before they cost this process anything."""
    keys = Keys(cfg.prefix)
    rates = {keys.key(MOCAP, body=f"car{v.id}"): 1.2 * NS / STEP_PERIOD_NS
             for v in scenario.spec.vehicles}
    if truth:
        rates |= {keys.key(TRUTH, body=f"car{v.id}"): 1.0 / MONITOR_PERIOD_S
                  for v in scenario.spec.vehicles}
    return downsampled(cfg, rates)


def run(args: argparse.Namespace) -> int:
    setup_logging()
    stop = stop_event()
    with ExitStack() as stack:
        mf = start(args, Host(), stack)
        log.info("mainframe: scenario %s, %d CAVs, %d zones, pid %d", mf.scenario.name,
                 len(mf.scenario.spec.vehicles), len(mf.scenario.road.zones), os.getpid())
        while not stop.is_set() and not mf.finished.wait(0.1):
            pass
        while not stop.is_set() and mf.stopped_reason:
            stop.wait(0.5)  # keep the e-stop standing until the runner ends us
        mf.end()
    return 0


def start(args: argparse.Namespace, host: Host, stack: ExitStack) -> Mainframe:
    """The mainframe, waiting for the runner's start; it runs until `stack` closes."""
    scenario = load_scenario(args.scenario, args.variant)
    link = stack.enter_context(host.link(receive_rates(link_config(args), scenario, args.truth),
                                         "mainframe", "main"))
    mf = Mainframe(scenario, link, args.truth)
    stack.callback(mf.end)
    link.ready()
    return mf
