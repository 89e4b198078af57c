"""`minicity mainframe SCENARIO`: the mainframe process.

The shell around `World`: one thread per CAV (as in the lab) takes that car's mocap poses,
runs its mode machine and publishes its reference (a human-driven car's thread only tracks it:
its occupancy of the zones ahead, which the CAVs plan around); each zone's coordinator answers plan
requests as a Zenoh queryable (`coord/<zone>/plan`), so a CAV's own computer could ask it
directly — the CAV threads ask it the same way. A baseline thread steps the yield/stop
controllers; the safety monitor watches ground truth (emulation) or mocap poses, the agents'
tracking errors and pose ages, and stops the run with an e-stop when it must. The run starts
when the runner says so (`admin/run`), which fixes the run's epoch.
"""

from __future__ import annotations

import argparse
import functools
import logging
import os
import queue
import threading
import time
from collections import Counter
from collections.abc import Callable

from drones.client import DroneClient
from mainframe.cav import NS, STEP_GAP_NS, STEP_PERIOD_NS, CavCore, Event
from mainframe.coordinator import PlanAnswer, PlanQuery
from mainframe.delivery import DroneModel, rendezvous
from mainframe.messages import answer_message, event_message, reference_message
from mainframe.monitor import SafetyMonitor
from mainframe.scenario import DroneSpec, Scenario, load_scenario
from mainframe.world import World
from minicity.clock_offsets import ClockFilter
from minicity.config import LinkConfig, add_link_args, downsampled, link_config
from minicity.errors import LinkError
from minicity.geometry import quaternion_yaw
from minicity.link import Link, Publisher
from minicity.shell import setup_logging, stop_event
from schemas.keys import (
    ESTOP,
    MAINFRAME_STATUS,
    MOCAP,
    PLAN,
    REFERENCE,
    RUN_CONTROL,
    STATUS,
    TRUTH,
    ZONE_EVENT,
    Keys,
)
from schemas.mainframe import MainframeStatus, PlanAnswerMsg, PlanQueryMsg, RunControl, ZoneEvent
from schemas.vehicle import EStop, MocapPose, Reference, TruthPose, VehicleStatus

log = logging.getLogger("minicity.mainframe")
POSE_STALE_NS = 500_000_000  # no pose for this long: stop renewing the car's reference
MONITOR_PERIOD_S = 0.05
CLOCK_PERIOD_S = 0.25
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
    def __init__(self, scenario: Scenario, link: Link, use_truth: bool) -> None:
        self.scenario = scenario
        self.link = link
        self.use_truth = use_truth
        self.physical = {v.id for v in scenario.spec.vehicles if v.physical}  # no truth for them
        self.world: World | None = None
        self.run = 0
        self.lock = threading.Lock()
        self.started = threading.Event()
        self.stop_run = threading.Event()
        self.stopped_reason = ""
        self.plans = 0
        self.monitor = SafetyMonitor()
        self.events: Publisher[ZoneEvent] = link.publisher(ZONE_EVENT)
        self.status: Publisher[MainframeStatus] = link.publisher(MAINFRAME_STATUS)
        self.estop: Publisher[EStop] = link.publisher(ESTOP)
        self.refs: dict[str, Publisher[Reference]] = {
            v.id: link.publisher(REFERENCE, car=v.id) for v in scenario.spec.vehicles}
        self.poses: dict[str, queue.SimpleQueue[MocapPose]] = {
            v.id: queue.SimpleQueue() for v in scenario.spec.vehicles}
        for zid in scenario.road.zones:
            link.serve(PLAN, functools.partial(self._serve_plan, zid), zone=zid)
        for v in scenario.spec.vehicles:
            link.subscribe(MOCAP, self.poses[v.id].put, body=f"car{v.id}")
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
                         (msg.epoch_ns - time.time_ns()) / NS)
            elif msg.command == "stop":
                self.stop_run.set()

    def _on_status(self, msg: VehicleStatus) -> None:
        world = self.world
        if msg.mode == "manual" and world is not None and msg.car in world.cavs:
            world.cavs[msg.car].manual = True  # its thread hands it over to human tracking
        if msg.mode == "auto":
            self.monitor.on_tracking(msg.car, msg.lateral_error, time.time_ns())

    def _on_alive(self, kind: str, car: str, alive: bool) -> None:
        """An agent's liveliness token came or went (killed: at once; hung: after its lease);
        the car's thread acts on it."""
        world = self.world
        cav = world.cavs.get(car) if world is not None else None
        if cav is None or cav.mode in ("human", "parked"):
            return
        if not alive:
            log.warning("car %s: its agent is gone", car)
            cav.agent_gone = True
        elif cav.mode == "failed":
            log.warning("car %s: its agent is back", car)
            cav.agent_back = True
        else:  # back before its thread saw it gone (or before its start): nothing happened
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
        answer, us = world.plan(zone, PlanQuery(q.vehicle, q.path,
                                                (q.t0_ns - world.epoch_ns) / NS, q.v0, q.length))
        with self.lock:
            self.plans += 1
        return answer_message(answer, world.epoch_ns, us)

    # --- the CAV threads ----------------------------------------------------------------
    def _plan_over_link(self, zone: str, query: PlanQuery) -> tuple[PlanAnswer, float]:
        """A CAV asks its zone's coordinator through Zenoh, as a CAV's own computer would."""
        assert self.world is not None
        epoch = self.world.epoch_ns
        msg = PlanQueryMsg(query.vehicle, query.path, epoch + round(query.t0 * NS), query.v0,
                           query.length)
        try:
            a = self.link.request_one(PLAN, msg, timeout_s=0.5, zone=zone)
        except LinkError as exc:
            return PlanAnswer(query.vehicle, query.path, False, query.t0, 0, 0, 0, 0, 0,
                              "link", str(exc)), 0.0
        return PlanAnswer(a.vehicle, a.path, a.feasible, (a.t0_ns - epoch) / NS,
                          (a.tf_ns - epoch) / NS, a.a, a.b, a.c, a.d, a.binding,
                          a.reason), a.compute_us

    def _take_pose(self, car: CavCore, pose: MocapPose) -> None:
        """A car's mocap pose into its core, and to the safety monitor where no ground truth
        stands in (a physical car, or a run without --truth)."""
        if pose.capture_ns > time.time_ns() + FUTURE_POSE_NS:  # a forged or broken clock
            self.link.ratelog.warning("future-pose", "car %s: pose captured %.3f s in the "
                                      "future dropped", car.id,
                                      (pose.capture_ns - time.time_ns()) / NS)
            return
        yaw = quaternion_yaw(pose.qx, pose.qy, pose.qz, pose.qw)
        car.on_pose(pose.x, pose.y, yaw, pose.capture_ns)
        if not self.use_truth or car.id in self.physical:
            self.monitor.on_pose(car.id, pose.capture_ns, pose.x, pose.y, yaw)

    def cav_thread(self, cav: CavCore, stop: threading.Event) -> None:
        """Take the car's poses, step its mode machine, publish what it says, log its events.

        Without a pose for `POSE_STALE_NS` the thread stops renewing the car's reference, so
        the car stops on its own (its agent's watchdog has already stopped it by then)."""
        assert self.world is not None
        others = self.world.others(self._plan_over_link)
        poses = self.poses[cav.id]
        pub = self.refs[cav.id]
        logged = 0
        last_pose = 0
        last_step = 0
        while not stop.is_set() and not self.stop_run.is_set():
            early = last_step + STEP_GAP_NS - time.time_ns()
            if early > 0:  # at most one step per period: the poses meanwhile are superseded
                stop.wait(early / NS)
            try:
                pose: MocapPose | None = poses.get(timeout=0.05)
            except queue.Empty:
                pose = None
            now = time.time_ns()
            if pose is not None:
                while True:  # only the newest pose matters
                    try:
                        pose = poses.get_nowait()
                    except queue.Empty:
                        break
                self._take_pose(cav, pose)
                last_pose = now
            if cav.manual:  # a station took it over: a human drives it for the rest of the run
                log.warning("car %s is driven from its station: tracked as a human car", cav.id)
                self.world.take_over(cav)
                self.human_thread(cav, stop)
                return
            if cav.agent_gone and cav.mode != "staged":
                logged = self._log_events(cav, self._failed(cav, stop, logged))
                continue
            if last_pose and now - last_pose < POSE_STALE_NS:
                last_step = now
                ref = cav.step(now, others)
                if ref is not None:
                    pub.put(reference_message(ref, pub.header(), now))
            logged = self._log_events(cav, logged)

    def _log_events(self, cav: CavCore, logged: int) -> int:
        assert self.world is not None
        while logged < len(cav.events):
            event = cav.events[logged]
            logged += 1
            self.events.put(event_message(event, self.events.header(), cav.path_id,
                                          self.world.epoch_ns))
        return logged

    def _failed(self, cav: CavCore, stop: threading.Event, logged: int) -> int:
        """The car's agent is gone: nothing is sent to it; it is an obstacle the others plan
        around until its agent is back, then it is handed back from where it stands."""
        assert self.world is not None
        cav.events.append(Event("failed", cav.id, cav.zone.zone if cav.zone else "",
                                time.time_ns(), cav.v))
        self.world.take_over(cav, "failed")
        logged = self._log_events(cav, logged)
        back = lambda: cav.agent_back or not cav.agent_gone  # noqa: E731 — token came back
        self.human_thread(cav, stop, until=back)
        if back():
            self.world.hand_back(cav, time.time_ns())
            log.warning("car %s: handed back (%s)", cav.id, cav.mode)
        return logged

    def human_thread(self, car: CavCore, stop: threading.Event,
                     until: Callable[[], bool] = lambda: False) -> None:
        """Track a human-driven (or failed) car: its poses make it an occupant of the zones
        ahead, at most every `HUMAN_PERIOD_NS`; it is sent nothing."""
        assert self.world is not None
        poses = self.poses[car.id]
        last_track = 0
        while not stop.is_set() and not self.stop_run.is_set() and not until():
            try:
                pose = poses.get(timeout=0.05)
            except queue.Empty:
                continue
            self._take_pose(car, pose)
            now = time.time_ns()
            if now - last_track >= HUMAN_PERIOD_NS:
                last_track = now
                self.world.track(car)

    # --- deliveries ---------------------------------------------------------------------
    def mission_thread(self, drone: DroneSpec, stop: threading.Event) -> None:
        """Fly drone to its car: take off at the start, and once the car has a zone plan,
        meet it at a point and time on that plan (`mainframe.delivery`)."""
        assert self.world is not None
        client = DroneClient(self.link, drone.id)
        try:
            client.wait_ready(30.0)
        except TimeoutError as exc:
            log.error("drone %s: %s", drone.id, exc)
            return
        takeoff = client.takeoff(drone.height)
        if not drone.deliver_to:
            return
        cav = self.world.cavs[drone.deliver_to]
        airborne = DroneModel(takeoff_s=0.0)
        meet = None
        while not stop.is_set() and not self.stop_run.is_set():
            plan = cav.plan
            if plan is not None:
                meet = rendezvous(plan, cav.path, (drone.x, drone.y), time.time_ns(), airborne)
                if meet is not None:
                    break
            stop.wait(0.05)
        if meet is None:
            return
        if takeoff.wait(30.0).outcome != "completed":
            log.error("drone %s: take-off %s", drone.id, takeoff.reason)
            return
        log.info("drone %s meets car %s at (%.2f, %.2f) in %.1f s", drone.id, cav.id, meet.x,
                 meet.y, (meet.t_ns - time.time_ns()) / NS)
        handle = client.land_on_car(f"car{cav.id}", meet.x, meet.y, meet.t_ns)
        try:
            result = handle.wait(60.0)
            log.info("drone %s: delivery %s %s", drone.id, result.outcome, result.reason)
        except TimeoutError:
            log.error("drone %s: no outcome of the delivery", drone.id)

    # --- the rest -----------------------------------------------------------------------
    def baseline_thread(self, stop: threading.Event) -> None:
        assert self.world is not None
        while not stop.wait(0.05) and not self.stop_run.is_set():
            self.world.step_baselines()

    def supervise(self, stop: threading.Event) -> None:
        """Status at 2 Hz and the safety monitor at 20 Hz until the run ends."""
        assert self.world is not None
        world = self.world
        cars = list(world.cavs)
        next_status = 0.0
        while not stop.wait(MONITOR_PERIOD_S):
            now = time.time_ns()
            reason = self.monitor.check(now, cars) if now >= world.epoch_ns else None
            if reason and not self.stopped_reason:
                self.stopped_reason = reason
                log.error("safety monitor: %s: e-stop", reason)
                for _ in range(3):
                    self.estop.put(EStop(self.estop.header(), True, reason))
                self.stop_run.set()
            if time.monotonic() >= next_status or self.stop_run.is_set():
                next_status = time.monotonic() + 0.5
                self._publish_status(now)
            if self.stop_run.is_set():
                return

    def clock_thread(self, stop: threading.Event) -> None:
        """Every host's clock offset at 4 Hz into the safety monitor: per host the best
        exchange of the last 2 s (`minicity.clock_offsets.ClockFilter`)."""
        clocks = ClockFilter(window=8)
        while not stop.is_set() and not self.stop_run.is_set():
            t = time.monotonic()
            best = clocks.add(self.link.clocks(timeout_s=CLOCK_PERIOD_S))
            now = time.time_ns()
            for host, c in best.items():
                self.monitor.on_clock(host, c.offset_ns, now)
            stop.wait(max(0.0, CLOCK_PERIOD_S - (time.monotonic() - t)))

    def _publish_status(self, now: int) -> None:
        world = self.world
        assert world is not None
        modes = Counter(c.mode for c in world.cavs.values())
        cavs = len(world.cavs) - modes.get("human", 0) - modes.get("failed", 0)
        zones = Counter(c.zone.zone for c in world.cavs.values()
                        if c.zone is not None and c.mode in ("zone", "baseline"))
        with self.lock:
            plans = self.plans
        self.status.put(MainframeStatus(
            self.status.header(), self.run, (now - world.epoch_ns) / NS, dict(modes),
            dict(zones), plans, modes.get("parked", 0), cavs,
            stopped=bool(self.stopped_reason), reason=self.stopped_reason,
            clock_offsets_ms={h: round(ms, 3) for h, ms in self.monitor.clock_ms.items()}))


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
    scenario = load_scenario(args.scenario, args.variant)
    stop = stop_event()
    with Link(receive_rates(link_config(args), scenario, args.truth), "mainframe",
              "main") as link:
        mf = Mainframe(scenario, link, args.truth)
        link.ready()
        log.info("mainframe: scenario %s, %d CAVs, %d zones, pid %d", scenario.name,
                 len(scenario.spec.vehicles), len(scenario.road.zones), os.getpid())
        while not stop.is_set() and not mf.started.wait(0.1):
            pass
        if mf.world is None:
            return 0
        threads = [threading.Thread(
            target=mf.human_thread if cav.mode == "human" else mf.cav_thread, args=(cav, stop),
            name=f"cav-{cid}", daemon=True) for cid, cav in mf.world.cavs.items()]
        threads += [threading.Thread(target=mf.mission_thread, args=(d, stop), daemon=True,
                                     name=f"drone-{d.id}") for d in scenario.spec.drones]
        threads.append(threading.Thread(target=mf.clock_thread, args=(stop,), daemon=True,
                                        name="clocks"))
        if mf.world.baselines:
            threads.append(threading.Thread(target=mf.baseline_thread, args=(stop,),
                                            daemon=True))
        for t in threads:
            t.start()
        mf.supervise(stop)
        while not stop.is_set() and mf.stop_run.is_set() and mf.stopped_reason:
            stop.wait(0.5)  # keep the e-stop standing until the runner ends us
        for t in threads:
            t.join(timeout=2.0)
    return 0
