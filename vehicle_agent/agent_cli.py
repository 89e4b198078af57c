"""`minicity agent --car 7 --map MAP`: the car's onboard software as its own process.

The shell around `onboard.AgentCore`: the link brings the car's mocap pose, its reference,
manual commands and e-stop; the CAN bus brings the motor controller's status. The control step
runs once per control period (50 Hz by default) under `step_rule.StepRule`: triggered by a
fresh pose and run in the call that delivers it, so that a pose turns into a motor command
within about a millisecond, or by the clock when no pose came for 1.5 periods (the watchdogs
still act). An e-stop brakes at once, outside the period. Status goes out at 10 Hz; at exit the
agent prints its timing as JSON. The shell reads no time and sleeps nowhere: its clock is
handed in (the link's by default).
"""

from __future__ import annotations

import argparse
import json
import logging
import statistics
import threading
from collections import deque
from collections.abc import Callable
from contextlib import ExitStack

import can

from mainframe.mapfile import load_map
from mainframe.roadmap import RoadMap
from minicity.arguments import Integer, Real
from minicity.clock import Clock, Timer
from minicity.config import add_link_args, link_config
from minicity.errors import InputError
from minicity.host import Host
from minicity.link import Link, Publisher
from minicity.shell import setup_logging, stop_event
from minicity.stats import percentile
from schemas.keys import ESTOP, MANUAL, MOCAP, REFERENCE, SCENE, STATUS, V2V
from schemas.vehicle import (
    EStop,
    ManualCommand,
    MocapPose,
    MocapScene,
    Reference,
    V2VState,
    VehicleStatus,
)
from vehicle_agent.bus import open_car_bus
from vehicle_agent.fleet import car_ids
from vehicle_agent.onboard import (
    AgentCore,
    AgentParams,
    DriveCommand,
    command_frames,
    take_frame,
)
from vehicle_agent.step_rule import CONTROL_HZ, StepRule

log = logging.getLogger("minicity.agent")
STATUS_PERIOD_NS = 100_000_000  # 10 Hz
V2V_PERIOD_NS = 50_000_000  # 20 Hz


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--car", required=True,
                        help="car id (e.g. 7); a fleet benchmark hosts several: 1,2,3")
    parser.add_argument("--map", required=True, help="map name or file")
    parser.add_argument("--body", help="mocap body name (default car<id>)")
    parser.add_argument("--rate", type=Real(1, 200), default=CONTROL_HZ,
                        help="control rate [Hz], 50–100")
    parser.add_argument("--vesc-id", type=Integer(0, 255), default=1)
    parser.add_argument("--station", help="the driver station allowed to drive this car")
    parser.add_argument("--v2v", action="store_true",
                        help="talk V2V: broadcast its state, listen to the cars' (platoons)")
    parser.add_argument("--can-interface", help="python-can interface (default: emulated bus)")
    parser.add_argument("--can-channel", help="python-can channel (default car<id>)")
    add_link_args(parser)


class AgentShell:
    """Wires the core to the link and CAN; owns the control period's timing."""

    def __init__(self, core: AgentCore, link: Link, bus: can.BusABC, vesc_id: int,
                 rate_hz: float, clock: Clock | None = None) -> None:
        self.core = core
        self.link = link
        self.bus = bus
        self.vesc_id = vesc_id
        self.clock = clock or link.clock
        self.period_ns = int(1e9 / rate_hz)
        self.rule = StepRule(self.period_ns)
        self.lock = threading.Lock()  # the core's state
        self._step_lock = threading.Lock()  # one step at a time, from either thread
        self.status: Publisher[VehicleStatus] = link.publisher(STATUS, car=core.car_id)
        self.v2v: Publisher[V2VState] | None = None  # set when it talks V2V
        self._next_v2v_ns = 0
        self.can_tx = 0
        self.can_rx = 0
        self.can_errors = 0
        self.bad_frames = 0
        self.steps = 0
        self.on_time = 0
        # the last 5 min of pose → command latencies (50 Hz; the e2e benchmark's figures):
        # kept without end, they were all of an agent's memory growth in a soak
        self.e2e_ms: deque[float] = deque(maxlen=15_000)
        self._pose_consumed_ns = 0
        self._last_step_ns = 0
        self._start_ns = self.clock.now_ns()
        self._running = False  # poses step the car only between start and stop
        self._deadline_timer: Timer | None = None
        self.failure: Exception | None = None  # a step that raised: the shell steps no more
        self.on_failure: Callable[[Exception], None] = lambda _exc: None
        self._servo_counter = 0
        self._next_status_ns = 0

    # Zenoh callbacks
    def on_pose(self, pose: MocapPose) -> None:
        with self.lock:
            self.core.on_pose(pose)
        if self._running and self.rule.on_pose(self.clock.now_ns(), self._last_step_ns):
            self._step_if_due()  # here, in Zenoh's thread: waking the clock's costs a hand-off

    def on_reference(self, ref: Reference) -> None:
        with self.lock:
            self.core.on_reference(ref)

    def on_manual(self, cmd: ManualCommand) -> None:
        with self.lock:
            if not self.core.on_manual(cmd, self.clock.now_ns()):
                self.link.ratelog.warning("manual", "refused manual command from station %s",
                                          cmd.station)

    def on_scene(self, scene: MocapScene) -> None:
        with self.lock:
            self.core.on_scene(scene)

    def on_v2v(self, state: V2VState) -> None:
        with self.lock:
            self.core.on_v2v(state)

    def on_mainframe(self, _kind: str, _id: str, alive: bool) -> None:
        with self.lock:
            self.core.on_mainframe(alive)

    def on_estop(self, msg: EStop) -> None:
        with self.lock:
            self.core.on_estop(msg.engaged, msg.reason, msg.header.stamp_ns)
            if msg.engaged:  # brake now, not at the next control period
                self._send(self.core.step(self.clock.now_ns()))

    # CAN (python-can's notifier thread)
    def on_frame(self, msg: can.Message) -> None:
        self.can_rx += 1
        with self.lock:
            if not take_frame(self.core, msg, self.vesc_id, self.clock.now_ns()):
                self.bad_frames += 1

    def on_can_error(self, exc: Exception) -> None:
        self.can_errors += 1
        log.warning("CAN bus error: %s", exc)

    # the control loop
    def _send(self, cmd: DriveCommand) -> None:
        self._servo_counter += 1
        try:
            for frame in command_frames(cmd, self.vesc_id, self._servo_counter):
                self.bus.send(frame)
                self.can_tx += 1
        except can.CanError as exc:
            self.on_can_error(exc)

    def start(self) -> None:
        """Poses step the car from now on, and the clock steps it at each deadline."""
        self._start_ns = self.clock.now_ns()
        self._running = True
        self._arm()

    def stop(self) -> None:
        self._running = False
        if self._deadline_timer is not None:
            self._deadline_timer.cancel()

    def _arm(self) -> None:
        self._deadline_timer = self.clock.call_at(self._deadline_ns(), self._on_deadline)

    def _on_deadline(self) -> None:
        """The clock's call at the deadline: a pose may have stepped meanwhile and moved it."""
        if not self._running:
            return
        try:
            if self.clock.now_ns() >= self._deadline_ns():
                self._step_if_due()
        except Exception as exc:  # a bug: the process ends on it, and the run stops safely
            log.exception("agent %s: step failed", self.core.car_id)
            self.failure = exc
            self._running = False
            self.on_failure(exc)
            return
        self._arm()

    def _deadline_ns(self) -> int:
        return self.rule.deadline(self._last_step_ns, self._start_ns)

    def _step_if_due(self) -> None:
        rule = self.rule
        with self._step_lock:
            now = self.clock.now_ns()
            last = self._last_step_ns
            with self.lock:
                pose = self.core.pose
                fresh = pose is not None and pose.capture_ns > self._pose_consumed_ns
                if not ((fresh and rule.on_pose(now, last)) or now >= self._deadline_ns()):
                    return
                cmd = self.core.step(now)
                if fresh and pose is not None:
                    self._pose_consumed_ns = pose.capture_ns
            self._send(cmd)
            sent = self.clock.now_ns()
            if fresh and pose is not None:
                self.e2e_ms.append((sent - pose.capture_ns) / 1e6)
            self.steps += 1
            if rule.on_time(now, last):
                self.on_time += 1
            self._last_step_ns = now
            if sent >= self._next_status_ns:
                self._next_status_ns = sent + STATUS_PERIOD_NS
                self._publish_status()
            if self.v2v is not None and sent >= self._next_v2v_ns:
                self._next_v2v_ns = sent + V2V_PERIOD_NS
                self._publish_v2v(self.v2v)

    def _publish_status(self) -> None:
        with self.lock:
            c = self.core
            t = c.track
            msg = VehicleStatus(self.status.header(), c.car_id, c.mode, t.path, t.s, t.v,
                                t.lateral_error, t.longitudinal_error, list(c.faults),
                                self.can_rx, self.can_tx, self.can_errors + self.bad_frames)
        self.status.put(msg)

    def _publish_v2v(self, pub: Publisher[V2VState]) -> None:
        with self.lock:
            path, s, v, a = self.core.own_v2v()
        if path:
            pub.put(V2VState(pub.header(), self.core.car_id, path, s, max(v, 0.0), a))

    def summary(self) -> dict[str, float | int]:
        lat = sorted(self.e2e_ms)
        return {
            "steps": self.steps,
            "deadline_hit": self.on_time / self.steps if self.steps else 0.0,
            "e2e_p50_ms": percentile(lat, 0.5),
            "e2e_p99_ms": percentile(lat, 0.99),
            "e2e_mean_ms": statistics.fmean(lat) if lat else 0.0,
            "can_tx": self.can_tx,
            "can_rx": self.can_rx,
            "bad_frames": self.bad_frames,
            "rejected_inputs": self.core.rejected,
            "aeb_brakes": self.core.aeb_brakes,
        }


def check(args: argparse.Namespace) -> None:
    cars = car_ids(args.car)
    if len(cars) > 1 and (args.body or args.station or args.can_interface or args.can_channel):
        raise InputError("--car", "", "several cars in one process take no --body, --station "
                         "or CAN options (each car gets its own emulated bus)")


def run(args: argparse.Namespace) -> int:
    setup_logging()
    check(args)
    stop = stop_event()
    with ExitStack() as stack:
        shells = start(args, Host(), stack)
        for s in shells:
            s.on_failure = lambda _exc: stop.set()
            if s.failure is not None:  # before it was told whom to tell
                stop.set()
        stop.wait()
        for s in shells:
            s.stop()
        for s in shells:
            print(json.dumps({"agent": s.core.car_id, **s.summary()}), flush=True)
    failed = next((s.failure for s in shells if s.failure is not None), None)
    if failed is not None:
        raise failed
    return 0


def start(args: argparse.Namespace, host: Host, stack: ExitStack) -> list[AgentShell]:
    """Every car's agent of `args`, stepping until `stack` closes."""
    check(args)
    road = load_map(args.map)
    shells = [_start(stack, host, road, car, args) for car in car_ids(args.car)]
    for s in shells:
        s.start()
        stack.callback(s.stop)
    return shells


def _start(stack: ExitStack, host: Host, road: RoadMap, car: str,
           args: argparse.Namespace) -> AgentShell:
    """One car's agent: its bus, its link, its subscriptions; closed by `stack`."""
    core = AgentCore(road, car, AgentParams(station=args.station))
    bus = stack.enter_context(host.can_bus(
        args.can_channel or f"car{car}",
        lambda: open_car_bus(car, args.can_interface, args.can_channel)))
    body = args.body or f"car{car}"
    # Every pose is taken, although the loop steps on every other one at 50 Hz: Zenoh's
    # downsampling keeps a pose by the time since the last one it kept, not since the loop's
    # last step, and would at times leave a period without one (measured: deadline_hit 0.96
    # → 0.84 at 15 cars).
    link = stack.enter_context(host.link(link_config(args), "agent", car))
    shell = AgentShell(core, link, bus, args.vesc_id, args.rate)
    host.listen(bus, shell.on_frame, stack)
    link.subscribe(MOCAP, shell.on_pose, body=body)
    link.subscribe(REFERENCE, shell.on_reference, car=car)
    link.subscribe(MANUAL, shell.on_manual, car=car)
    link.subscribe(ESTOP, shell.on_estop)
    link.watch_alive(shell.on_mainframe, kind="mainframe")
    link.subscribe(SCENE, shell.on_scene)
    if args.v2v:  # every car's: it follows whichever car its mainframe names
        shell.v2v = link.publisher(V2V, car=car)
        link.subscribe(V2V, shell.on_v2v)
    link.ready()
    log.info("agent %s: %s on %s, map %s, %.0f Hz", car, link.node, bus.channel_info, road.name,
             args.rate)
    stack.callback(_log_drive, core)
    return shell


def _log_drive(core: AgentCore) -> None:
    """What the agent measured of its car: a lab's first look at an uncalibrated one."""
    tau = core.drive.tau
    log.info("agent %s: drive measured: speed scale %.3f, speed-loop lag %s", core.car_id,
             core.drive.scale, f"{tau:.3f} s" if tau is not None else "not yet")
