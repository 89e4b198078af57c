"""`minicity emulator --car 7`: one virtual car's hardware as its own process.

Motor controller, servo and body physics integrated in steps of at most 1/`--physics-hz`
(≥ 200 Hz), up to each frame's arrival and each truth tick; commands come in and status goes
out on the car's CAN bus, exactly as with the real parts; the body's ground truth is published
at `--truth-hz` on `<prefix>/truth/<body>` for the mocap emulator, the safety monitor and the
recorder. It listens to nothing on Zenoh: it is hardware.
"""

from __future__ import annotations

import argparse
import logging
import math
import random
import threading
from contextlib import ExitStack
from pathlib import Path

import can

from mainframe.mapfile import load_map
from mainframe.roadmap import RoadMap
from minicity.arguments import Integer, Real, in_dir, text
from minicity.clock import NS, Clock, Timer
from minicity.config import add_link_args, link_config
from minicity.errors import InputError
from minicity.host import Host
from minicity.link import Publisher
from minicity.shell import setup_logging, stop_event
from schemas.keys import TRUTH
from schemas.vehicle import TruthPose
from vehicle_agent.body import Body, BodyParams
from vehicle_agent.bus import open_car_bus
from vehicle_agent.car_model import (
    CALIBRATION_DIR,
    CAR_MODELS,
    Calibration,
    CarModel,
    CarParts,
    car_parts,
    load_calibration,
)
from vehicle_agent.fleet import car_ids
from vehicle_agent.hardware import TRUTH_HZ, HardwareParams, VirtualCar
from vehicle_agent.motor import (
    LAB_TIMEOUT_BRAKE_CURRENT,
    LAB_TIMEOUT_MS,
    Motor,
    MotorParams,
    MotorState,
)
from vehicle_agent.servo import Servo

log = logging.getLogger("minicity.emulator")


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--car", required=True,
                        help="car id (e.g. 7); a fleet benchmark hosts several: 1,2,3")
    parser.add_argument("--body", help="mocap body name (default car<id>)")
    parser.add_argument("--map", help="map name or file, to place the car with --path/--s")
    parser.add_argument("--path", help="start on this path of the map ...")
    parser.add_argument("--s", default="0", help="... at this arc length [m] (one per car)")
    parser.add_argument("--x", type=Real(-1000, 1000), default=0.0,
                        help="start x [m] (without --path)")
    parser.add_argument("--y", type=Real(-1000, 1000), default=0.0, help="start y [m]")
    parser.add_argument("--yaw", type=Real(-360, 360), default=0.0, help="start heading [deg]")
    parser.add_argument("--vesc-id", type=Integer(0, 255),
                        default=1)
    parser.add_argument("--physics-hz", type=Real(200, 100_000), default=200.0,
                        help="integration rate")
    parser.add_argument("--truth-hz", type=Real(above=0, hi=100_000), default=TRUTH_HZ,
                        help="ground-truth rate; the process wakes this often (the mocap "
                        "emulator carries truth forward to each exposure: docs/mocap.md)")
    parser.add_argument("--status-hz", type=Real(0, 1000), default=50.0, help="VESC STATUS rate")
    parser.add_argument("--status4-hz", type=Real(0, 1000), default=5.0,
                        help="VESC STATUS_4 rate (the slow status group)")
    parser.add_argument("--status5-hz", type=Real(0, 1000), default=5.0,
                        help="VESC STATUS_5 rate (the slow status group)")
    parser.add_argument("--timeout-ms", type=Integer(10, 10_000), default=LAB_TIMEOUT_MS,
                        help="the motor controller's command timeout (VESC timeout_msec)")
    parser.add_argument("--timeout-brake-current", type=Real(0, 100),
                        default=LAB_TIMEOUT_BRAKE_CURRENT,
                        help="[A] braking after the timeout (VESC timeout_brake_current; 0: coast)")
    parser.add_argument("--noise", type=Real(0, 10), default=1.0,
                        help="scale of the body's speed and yaw disturbances (0: none)")
    parser.add_argument("--car-model", type=text, default="ideal",
                        help="ideal | lab (docs/car_model.md); one, or one per car: lab,ideal")
    parser.add_argument("--calibration", type=in_dir, default=str(CALIBRATION_DIR), metavar="DIR",
                        help="folder of the cars' calibration sheets (car<id>.yaml) that "
                        "--car-model lab builds each car from")
    parser.add_argument("--seed", type=Integer(0), default=0)
    parser.add_argument("--can-interface", help="python-can interface (default: emulated bus)")
    parser.add_argument("--can-channel", help="python-can channel (default car<id>)")
    add_link_args(parser)


def start_pose(args: argparse.Namespace, road: RoadMap | None, path: str | None,
               s: float) -> tuple[float, float, float]:
    if path:
        if road is None:
            raise InputError("--path", "", "needs --map")
        if path not in road.paths:
            raise InputError("--path", "", f"no path {path!r} in map {road.name}")
        pose = road.paths[path].pose(s)
        return pose.x, pose.y, pose.heading
    return args.x, args.y, math.radians(args.yaw)


def car_models(args: argparse.Namespace, cars: list[str]) -> list[CarModel]:
    """The model of each car: `--car-model lab` for all, or `lab,ideal,…` one per car."""
    names = args.car_model.split(",")
    if len(names) == 1:
        names *= len(cars)
    for name in names:
        if name not in CAR_MODELS:
            raise InputError("--car-model", "", f"{name!r}: one of {', '.join(CAR_MODELS)}")
    if len(names) != len(cars):
        raise InputError("--car-model", "", f"{len(cars)} cars need one value or as many")
    return names  # type: ignore[return-value]


def placements(args: argparse.Namespace) -> list[tuple[str, str | None, float]]:
    """(car, path, s) per car of `--car 1,2,3 --path A,B,C --s 0,1.5,3` (one each: one car)."""
    cars = car_ids(args.car)
    paths = args.path.split(",") if args.path else [None] * len(cars)
    try:
        arcs = [float(x) for x in args.s.split(",")]
    except ValueError:
        raise InputError("--s", "", f"{args.s!r}: a number, or one per car") from None
    if len(paths) != len(cars) or len(arcs) != len(cars):
        raise InputError("--car", "", f"{len(cars)} cars need as many --path and --s values")
    if len(cars) > 1 and (args.body or args.can_interface or args.can_channel):
        raise InputError("--car", "", "several cars in one process take no --body or CAN "
                         "options (each car gets its own emulated bus)")
    return list(zip(cars, paths, arcs, strict=True))


def check(args: argparse.Namespace) -> None:
    if args.truth_hz > args.physics_hz:
        raise InputError("--truth-hz", "", f"must be ≤ --physics-hz, got {args.truth_hz}")


def run(args: argparse.Namespace) -> int:
    setup_logging()
    check(args)
    stop = stop_event()
    with ExitStack() as stack:
        start(args, Host(), stack)
        stop.wait()
    return 0


def start(args: argparse.Namespace, host: Host, stack: ExitStack) -> list[EmulatorShell]:
    """Every car's hardware of `args`, running until `stack` closes."""
    check(args)
    road = load_map(args.map) if args.map else None
    where = placements(args)
    models = car_models(args, [car for car, _, _ in where])
    cars = [(car, start_pose(args, road, path, s), model, load_calibration(
        car, Path(args.calibration)) if model == "lab" else None)
        for (car, path, s), model in zip(where, models, strict=True)]
    return [_start_car(stack, host, car, pose, i, args, parts(args, model, sheet, i))
            for i, (car, pose, model, sheet) in enumerate(cars)]


def parts(args: argparse.Namespace, model: CarModel, sheet: Calibration | None,
          i: int) -> CarParts:
    """What car `i` of the process is built from: its model, its sheet, the options."""
    bp = BodyParams()
    bp = BodyParams(speed_noise=bp.speed_noise * args.noise, yaw_noise=bp.yaw_noise * args.noise)
    motor = MotorParams(timeout_s=args.timeout_ms / 1000,
                        timeout_brake_current=args.timeout_brake_current)
    return car_parts(model, motor, bp, sheet, random.Random(f"charge:{args.seed}:{i}"))


def _start_car(stack: ExitStack, host: Host, car_id: str, pose: tuple[float, float, float],
               i: int, args: argparse.Namespace, parts: CarParts) -> EmulatorShell:
    """One car's hardware: its bus, its link, its physics on the clock."""
    x, y, yaw = pose
    body_name = args.body or f"car{car_id}"
    car = VirtualCar(
        HardwareParams(vesc_id=args.vesc_id, status_hz=args.status_hz,
                       status4_hz=args.status4_hz, status5_hz=args.status5_hz),
        motor=Motor(parts.motor, MotorState(charge=parts.charge)),
        servo=Servo(parts.servo),
        body=Body(parts.body, x=x, y=y, yaw=yaw, rng=random.Random(args.seed + i)),
    )
    bus = stack.enter_context(host.can_bus(
        args.can_channel or f"car{car_id}",
        lambda: open_car_bus(car_id, args.can_interface, args.can_channel)))
    link = stack.enter_context(host.link(link_config(args), "emulator", car_id))
    shell = EmulatorShell(car, bus, link.publisher(TRUTH, body=body_name), body_name,
                          link.clock, args.physics_hz, args.truth_hz)
    host.listen(bus, shell.on_frame, stack)
    shell.start()
    stack.callback(shell.stop)
    link.ready()
    log.info("car %s hardware on %s, truth on %s", car_id, bus.channel_info, shell.truth.key)
    stack.callback(lambda: log.info("car %s: %d frames taken, %d rejected", car_id,
                                    car.received, car.rejected))
    return shell


class EmulatorShell:
    """The car's hardware on the clock: the physics is integrated up to each frame's arrival
    before the frame is applied (a command acts from the moment it arrives), and up to each
    truth tick, when the body's pose goes out."""

    def __init__(self, car: VirtualCar, bus: can.BusABC, truth: Publisher[TruthPose],
                 body_name: str, clock: Clock, physics_hz: float, truth_hz: float) -> None:
        self.car = car
        self.bus = bus
        self.truth = truth
        self.body_name = body_name
        self.clock = clock
        self.dt = 1.0 / physics_hz
        self.period_ns = round(NS / truth_hz)
        self.lock = threading.Lock()  # the frames' thread and the clock's
        self._timer: Timer | None = None

    def start(self) -> None:
        with self.lock:
            self.car.advance(self.clock.now_ns() / NS, self.dt)
        self._timer = self.clock.every(self.period_ns, self._tick, first_ns=self.clock.now_ns())

    def stop(self) -> None:
        if self._timer is not None:
            self._timer.cancel()

    def on_frame(self, msg: can.Message) -> None:
        with self.lock:
            now = self.clock.now_ns() / NS
            out = self.car.advance(now, self.dt)
            out += self.car.receive(msg, now)
        self._send(out)

    def _tick(self) -> None:
        with self.lock:
            out = self.car.advance(self.clock.now_ns() / NS, self.dt)
            b = self.car.body
            pose = TruthPose(self.truth.header(), self.body_name, b.x, b.y, b.yaw, v=b.v)
        self._send(out)
        self.truth.put(pose)

    def _send(self, frames: list[can.Message]) -> None:
        for frame in frames:
            try:
                self.bus.send(frame)
            except can.CanError as exc:
                log.warning("CAN send failed: %s", exc)
