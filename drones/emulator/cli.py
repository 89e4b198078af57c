"""`minicity drone-emulator --drone 3`: one virtual drone — autopilot and airframe — as a process.

A MAVLink 2 vehicle (ardupilotmega dialect, MAV_TYPE_QUADROTOR, system id = the drone id) on
UDP, by default `udpin:127.0.0.1:<14560 + drone>`: it talks to whoever sends it a packet (the
aerial agent, a ground station) and waits for them to speak first, like a real autopilot
behind a telemetry link. The autopilot core (`autopilot.py`) and the airframe
(`drone_dynamics.py`) are stepped at `--physics-hz` on a steady clock; between steps the
process sleeps in `select` on its socket, so a packet is taken the moment it arrives. The
airframe's ground truth goes out on `<prefix>/truth/drone<id>` for the mocap emulator; on
Zenoh it listens to nothing: it is hardware. It prints one JSON line when ready and one with
its counters when it stops. In `--mode sim` (`start`) the same shell is stepped by the virtual
clock, its datagrams on an in-process socket.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import random
import select
import threading
import time
from contextlib import ExitStack
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mav

from drones.emulator.autopilot import Autopilot, AutopilotParams
from drones.emulator.dynamics import Drone, DroneParams
from drones.emulator.vehicle import VehicleMavlink
from drones.mavlink_udp import Endpoint, MavlinkUdp, default_endpoint, parse_endpoint
from drones.shell import MavlinkShell
from minicity.arguments import Integer, Real
from minicity.clock import Clock
from minicity.config import add_link_args, link_config
from minicity.errors import InputError
from minicity.host import Host
from minicity.link import Publisher
from minicity.shell import setup_logging, stop_event
from schemas.keys import TRUTH
from schemas.vehicle import TruthPose

log = logging.getLogger("minicity.drone_emulator")
NS = 1_000_000_000


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--drone", required=True, type=Integer(1, 250),
                        help="drone id, 1–250 (its system id)")
    parser.add_argument("--mavlink", metavar="ENDPOINT",
                        help="udpin:HOST:PORT (default udpin:127.0.0.1:<14560 + drone>)")
    parser.add_argument("--body", help="mocap body name (default drone<id>)")
    parser.add_argument("--x", type=Real(-1000, 1000), default=0.0, help="start x on the floor [m]")
    parser.add_argument("--y", type=Real(-1000, 1000), default=0.0, help="start y [m]")
    parser.add_argument("--yaw", type=Real(-360, 360), default=0.0, help="start heading [deg]")
    parser.add_argument("--physics-hz", type=Real(100, 10_000), default=100.0, help="[Hz]")
    parser.add_argument("--truth-hz", type=Real(above=0, hi=10_000), default=100.0, help="[Hz]")
    parser.add_argument("--position-source", choices=["vision", "internal"], default="vision",
                        help="vision: the EKF needs VISION_POSITION_ESTIMATE (as on the lab's "
                        "drones); internal: always has a position")
    parser.add_argument("--link-timeout", type=Real(above=0, hi=600), default=5.0,
                        help="GCS heartbeat lost this long → failsafe [s] (FS_GCS_TIMEOUT; keep "
                        "it ≥ 2 heartbeat periods)")
    parser.add_argument("--link-action", choices=["land", "rtl"], default="land")
    parser.add_argument("--disarm-delay", type=Real(0, 3600), default=10.0,
                        help="auto-disarm on the ground after [s] (DISARM_DELAY)")
    parser.add_argument("--gcs-sysid", type=Integer(1, 255), default=255, help="SYSID_MYGCS")
    parser.add_argument("--battery", type=Real(0, 100), default=100.0,
                        help="start charge [%%]")
    parser.add_argument("--gusts", type=Real(0, 10), default=1.0,
                        help="scale of the gusts (0: calm)")
    parser.add_argument("--seed", type=Integer(0), default=0)
    parser.add_argument("--log-setpoints", action="store_true",
                        help="print every setpoint's receive time at exit (benchmarks)")
    add_link_args(parser)


def _check(args: argparse.Namespace) -> None:
    if args.truth_hz > args.physics_hz:
        raise InputError("--truth-hz", "", "must be ≤ --physics-hz")


def _endpoint(args: argparse.Namespace) -> Endpoint:
    try:
        endpoint = parse_endpoint(args.mavlink) if args.mavlink else default_endpoint(
            "udpin", args.drone)
    except ValueError as exc:
        raise InputError("--mavlink", "", str(exc)) from None
    if endpoint.mode != "udpin":
        raise InputError("--mavlink", "", "a vehicle listens: use udpin:HOST:PORT")
    return endpoint


class DroneShell(MavlinkShell):
    """The autopilot and airframe between the MAVLink socket and the link: `on_readable` takes
    what arrived (and answers at once), `tick` steps the physics one period."""

    def __init__(self, vehicle: VehicleMavlink, udp: MavlinkUdp, truth: Publisher[TruthPose],
                 body: str, clock: Clock, physics_hz: float, truth_hz: float) -> None:
        self.vehicle = vehicle
        self.udp = udp
        self.truth = truth
        self.body = body
        self.clock = clock
        self.dt = 1.0 / physics_hz
        self.period_ns = round(NS / physics_hz)
        self.truth_every = max(1, round(physics_hz / truth_hz))
        self._ticks = 0

    def on_readable(self) -> None:
        now = self.clock.now_ns()
        for msg, _addr in self.udp.receive(now):
            self.vehicle.receive(msg, now)
        self._send(now)  # acknowledge at once, not at the next tick

    def tick(self) -> None:
        now = self.clock.now_ns()
        self.vehicle.ap.step(self.dt, now)
        self._send(now)
        if self._ticks % self.truth_every == 0:
            x, y, z, yaw, v = self.vehicle.truth()
            self.truth.put(TruthPose(self.truth.header(now), self.body, x, y, yaw, v=v, z=z))
        self._ticks += 1

    def run(self, stop: threading.Event) -> None:
        """The wall clock's driver (hil): sleep in `select` on the socket until the next tick."""
        next_tick = time.monotonic()
        while not stop.is_set():
            wait = next_tick - time.monotonic()
            if wait > 0:
                if select.select([self.udp], [], [], wait)[0]:
                    self.on_readable()
                continue
            self.tick()
            next_tick += self.dt
            if time.monotonic() - next_tick > 0.1:  # far behind (machine stalled): skip ahead
                next_tick = time.monotonic()

    def _send(self, now: int) -> None:
        msgs = self.vehicle.outgoing(now)
        for msg in msgs:
            if msg.get_msgId() == mav.MAVLINK_MSG_ID_STATUSTEXT:
                log.info("drone %d: %s", self.vehicle.ap.sysid, msg.text)
        self.udp.send(*msgs)

    def summary(self) -> dict[str, Any]:
        v = self.vehicle
        out = {"drone": v.ap.sysid, "mavlink": self.udp.counters(), **v.counters,
               "autopilot": v.ap.counters, "hard_landings": v.ap.drone.hard_landings,
               "battery_pct": v.ap.battery_pct()}
        if v.setpoints.enabled:
            out["setpoints"] = v.setpoints.rows
        return out


def _shell(args: argparse.Namespace, host: Host, stack: ExitStack) -> DroneShell:
    _check(args)
    endpoint = _endpoint(args)
    body = args.body or f"drone{args.drone}"
    gust = DroneParams().gust_accel * args.gusts
    drone = Drone(DroneParams(gust_accel=gust), x=args.x, y=args.y,
                  yaw=math.radians(args.yaw), charge=args.battery / 100,
                  rng=random.Random(args.seed))
    params = AutopilotParams(gcs_sysid=args.gcs_sysid, link_timeout_s=args.link_timeout,
                             link_action=args.link_action, position_source=args.position_source,
                             disarm_delay_s=args.disarm_delay)
    vehicle = VehicleMavlink(Autopilot(params, drone, args.drone))
    vehicle.setpoints.enabled = args.log_setpoints
    link = stack.enter_context(host.link(link_config(args), "emulator", body))
    try:
        udp = stack.enter_context(MavlinkUdp(endpoint, args.drone, 1,
                                             sock=host.datagram_socket(), clock=link.clock))
    except OSError as exc:
        raise InputError("--mavlink", "", f"cannot bind {endpoint}: {exc}") from None
    shell = DroneShell(vehicle, udp, link.publisher(TRUTH, body=body), body, link.clock,
                       args.physics_hz, args.truth_hz)
    link.ready()
    log.info("drone %d: MAVLink on %s, truth on %s", args.drone, endpoint, shell.truth.key)
    return shell


def run(args: argparse.Namespace) -> int:
    setup_logging()
    stop = stop_event()
    with ExitStack() as stack:
        shell = _shell(args, Host(), stack)
        print(json.dumps({"ready": f"emulator/{shell.body}", "mavlink": str(shell.udp.endpoint)}),
              flush=True)
        shell.run(stop)
        print(json.dumps(shell.summary()), flush=True)
    return 0


def start(args: argparse.Namespace, host: Host, stack: ExitStack) -> DroneShell:
    """The drone on the host's clock (sim)."""
    shell = _shell(args, host, stack)
    shell.start()
    stack.callback(shell.stop)
    return shell
