"""`minicity aerial-agent --drone 3`: one drone's agent, Zenoh on one side, MAVLink on the other.

The shell around `aerial_core.AerialCore`. Zenoh brings high-level commands on
`drone/<id>/command` (each answered on `drone/<id>/result`), the drone's own mocap pose on
`mocap/drone<id>` (forwarded to the autopilot as VISION_POSITION_ESTIMATE, as on a real drone)
and, while a command tracks one, another body's pose (a car). MAVLink goes to the autopilot on
UDP, by default `udpout:127.0.0.1:<14560 + drone>` as system 255, component 191; the agent
speaks first (HEARTBEAT at 1 Hz from the start) so a `udpin` vehicle learns where to answer.
The main thread sleeps in `select` on the MAVLink socket and steps the core at `--rate`;
commands are handled in Zenoh's thread the moment they arrive, so a go-to's setpoint leaves
within the same callback. Status goes out on `drone/<id>/status` at 10 Hz. It prints one JSON
line when ready and one with its counters when it stops. In `--mode sim` (`start`) the clock
steps the same shell, its datagrams on an in-process socket.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import select
import threading
from contextlib import ExitStack
from typing import Any

from drones.agent.core import AerialCore, AgentParams
from drones.agent.mavlink import AgentMavlink
from drones.mavlink_udp import MavlinkUdp, default_endpoint, parse_endpoint
from drones.shell import MavlinkShell
from minicity.arguments import Integer, Real
from minicity.config import add_link_args, link_config
from minicity.errors import InputError
from minicity.host import Host
from minicity.link import Link, Subscription
from minicity.shell import setup_logging, stop_event
from schemas.aerial import CommandResult, DroneCommand, DroneStatus
from schemas.keys import DRONE_COMMAND, DRONE_RESULT, DRONE_STATUS, MOCAP
from schemas.vehicle import MocapPose

log = logging.getLogger("minicity.aerial")
NS = 1_000_000_000
STATUS_PERIOD_NS = 100_000_000  # 10 Hz
HEARTBEAT_PERIOD_NS = NS  # 1 Hz, as MAVLink asks of every component


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--drone", required=True, help="drone id (e.g. 3)")
    parser.add_argument("--mavlink", metavar="ENDPOINT",
                        help="udpout:HOST:PORT or udpin:HOST:PORT "
                        "(default udpout:127.0.0.1:<14560 + drone>)")
    parser.add_argument("--source-system", type=Integer(1, 255), default=255,
                        help="this end's MAVLink system id (the autopilot's SYSID_MYGCS)")
    parser.add_argument("--source-component", type=Integer(0, 255), default=191,
                        help="this end's component id (191: onboard computer)")
    parser.add_argument("--target-system", type=Integer(1, 255),
                        help="the autopilot's system id (default: the drone id)")
    parser.add_argument("--target-component", type=Integer(0, 255), default=1)
    parser.add_argument("--body", help="mocap body name (default drone<id>)")
    parser.add_argument("--rate", type=Real(1, 500), default=50.0, help="core step rate [Hz]")
    parser.add_argument("--telemetry-hz", type=Real(0.1, 400), default=50.0,
                        help="LOCAL_POSITION_NED and ATTITUDE rate asked of the autopilot")
    parser.add_argument("--vision-hz", type=Real(0, 400), default=50.0,
                        help="VISION_POSITION_ESTIMATE rate at most (0: do not send)")
    parser.add_argument("--link-timeout", type=Real(above=0, hi=600), default=2.0,
                        help="autopilot heartbeat older than this: link lost [s]")
    parser.add_argument("--max-height", type=Real(above=0, hi=100), default=2.5, help="[m]")
    parser.add_argument("--origin", metavar="LAT,LON,ALT",
                        help="send SET_GPS_GLOBAL_ORIGIN (deg, deg, m) on every link-up: a real "
                        "ArduPilot without GPS needs its EKF origin set once")
    add_link_args(parser)


def _check(args: argparse.Namespace) -> int:
    """The autopilot's system id; InputError for a bad argument."""
    target = args.target_system
    if target is None:
        if not args.drone.isdigit():
            raise InputError("--target-system", "", f"needed: drone id {args.drone!r} is no "
                             "number")
        target = int(args.drone)
        if not 1 <= target <= 255:
            raise InputError("--target-system", "", f"needed: drone id {target} is no "
                             "MAVLink system id (1–255)")
    return target


def _origin(text: str | None) -> tuple[float, float, float] | None:
    if text is None:
        return None
    try:
        lat, lon, alt = (float(v) for v in text.split(","))
    except ValueError:
        raise InputError("--origin", "", f"expected LAT,LON,ALT in degrees and metres, got "
                         f"{text!r}") from None
    if not (-90 <= lat <= 90 and -180 <= lon <= 180 and math.isfinite(alt)):
        raise InputError("--origin", "", f"latitude/longitude out of range: {text!r}")
    return lat, lon, alt


class AgentShell(MavlinkShell):
    """Wires the core to Zenoh and the MAVLink socket; owns the loop's timing."""

    def __init__(self, core: AerialCore, bridge: AgentMavlink, udp: MavlinkUdp, link: Link,
                 rate_hz: float, origin: tuple[float, float, float] | None = None) -> None:
        self.core = core
        self.origin = origin
        self.bridge = bridge
        self.udp = udp
        self.link = link
        self.period_ns = int(NS / rate_hz)
        self.clock = link.clock
        self.lock = threading.Lock()
        self._next_beat = self._next_status = 0
        self._was_ok = False
        drone = core.p.drone
        self.results = link.publisher(DRONE_RESULT, drone=drone)
        self.status = link.publisher(DRONE_STATUS, drone=drone)
        self.commands: Subscription[Any] | None = None
        self.bodies: dict[str, Subscription[MocapPose]] = {}

    # Zenoh callbacks
    def on_command(self, cmd: DroneCommand) -> None:
        now = self.clock.now_ns()
        with self.lock:
            self.core.on_command(cmd, now)
            self._flush(now)

    def on_own_pose(self, pose: MocapPose) -> None:
        with self.lock:
            self.core.on_pose(pose)
            msg = self.bridge.vision(pose)
        if msg is not None:
            self.udp.send(msg)

    def on_body_pose(self, pose: MocapPose) -> None:
        with self.lock:
            self.core.on_pose(pose)

    def _flush(self, now: int) -> None:
        """Send what the core asked for and publish its results (under the lock)."""
        actions, results = self.core.take()
        if actions:
            self.udp.send(*self.bridge.messages(actions, now))
        for r in results:
            self.results.put(CommandResult(
                self.results.header(), self.core.p.drone, r.id, r.command, r.outcome, r.reason,
                r.command_stamp_ns, r.error_m, r.wait_s, r.flight_s))
            log.info("drone %s: %s %s %s%s", self.core.p.drone, r.command, r.id, r.outcome,
                     f" ({r.reason})" if r.reason else "")

    # the loop
    def on_readable(self) -> None:
        """What the autopilot sent, into the core, and what the core says at once."""
        now = self.clock.now_ns()
        msgs = self.udp.receive(now)
        with self.lock:
            for msg, _addr in msgs:
                self.bridge.receive(msg, now)
            self._flush(now)

    def tick(self) -> None:
        """One step of the core: heartbeat at 1 Hz, the core's actions, status at 10 Hz."""
        now = self.clock.now_ns()
        if now >= self._next_beat:
            self._next_beat = now + HEARTBEAT_PERIOD_NS
            self.udp.send(self.bridge.heartbeat())
        with self.lock:
            self.core.step(now)
            self._flush(now)
            if self.core.link_ok != self._was_ok:
                self._was_ok = self.core.link_ok
                (log.info if self._was_ok else log.warning)(
                    "drone %s: autopilot link %s", self.core.p.drone,
                    "up" if self._was_ok else "lost")
                if self._was_ok and self.origin is not None:
                    self.udp.send(self.bridge.origin(*self.origin, now))
            wanted = self.core.wanted_bodies()
        self._sync_bodies(wanted)
        if now >= self._next_status:
            self._next_status = now + STATUS_PERIOD_NS
            self.status.put(self._status(now))

    def run(self, stop: threading.Event) -> None:
        """The wall clock's driver (hil): sleep in `select` on the socket until the next step."""
        next_tick = self.clock.now_ns()
        while not stop.is_set():
            wait = (next_tick - self.clock.now_ns()) / NS
            if wait > 0 and select.select([self.udp], [], [], wait)[0]:
                self.on_readable()
                continue
            now = self.clock.now_ns()
            next_tick += self.period_ns
            if now - next_tick > 10 * self.period_ns:  # far behind: skip ahead
                next_tick = now + self.period_ns
            self.tick()

    def _sync_bodies(self, wanted: set[str]) -> None:
        """Subscribe to the bodies a command tracks, and only while it does."""
        for body in wanted - set(self.bodies):
            self.bodies[body] = self.link.subscribe(MOCAP, self.on_body_pose, body=body)
        for body in set(self.bodies) - wanted:
            self.bodies.pop(body).close()

    def counters(self) -> dict[str, int]:
        bad_commands = self.commands.stats.bad_payload if self.commands else 0
        return {**self.bridge.counters, "tx": self.udp.tx, "bad": self.udp.bad,
                "bad_commands": bad_commands}

    def _status(self, now: int) -> DroneStatus:
        counters = self.counters()
        with self.lock:
            self.core.bad_commands = counters["bad_commands"]
            return self.core.status(self.status.header(now), now, counters)

    def summary(self) -> dict[str, Any]:
        c = self.core
        return {"drone": c.p.drone, "mavlink": self.udp.counters(), **self.counters(),
                "refused": c.refused, "link_losses": c.link_losses, "stray_acks": c.stray_acks}


def _shell(args: argparse.Namespace, host: Host, stack: ExitStack) -> AgentShell:
    target = _check(args)
    origin = _origin(args.origin)
    try:
        if args.mavlink:
            endpoint = parse_endpoint(args.mavlink)
        elif args.drone.isdigit():
            endpoint = default_endpoint("udpout", int(args.drone))
        else:
            raise InputError("--mavlink", "", f"needed: drone id {args.drone!r} is no number")
    except ValueError as exc:
        raise InputError("--mavlink", "", str(exc)) from None
    params = AgentParams(drone=args.drone, body=args.body or "", link_timeout_s=args.link_timeout,
                         telemetry_hz=args.telemetry_hz, max_height=args.max_height)
    core = AerialCore(params)
    bridge = AgentMavlink(core, target, args.target_component, args.vision_hz)
    link = stack.enter_context(host.link(link_config(args), "aerial", args.drone))
    try:
        udp = stack.enter_context(MavlinkUdp(endpoint, args.source_system,
                                             args.source_component,
                                             sock=host.datagram_socket(), clock=link.clock))
    except OSError as exc:
        raise InputError("--mavlink", "", f"cannot open {endpoint}: {exc}") from None
    shell = AgentShell(core, bridge, udp, link, args.rate, origin)
    link.subscribe(MOCAP, shell.on_own_pose, body=params.body_name)
    shell.commands = link.subscribe(DRONE_COMMAND, shell.on_command, drone=args.drone)
    link.ready()
    host_, port = udp.local_address
    log.info("drone %s: %s, MAVLink %s (local %s:%d), autopilot %d/%d", args.drone,
             link.node, endpoint, host_, port, target, args.target_component)
    return shell


def run(args: argparse.Namespace) -> int:
    setup_logging()
    stop = stop_event()
    with ExitStack() as stack:
        shell = _shell(args, Host(), stack)
        host, port = shell.udp.local_address
        print(json.dumps({"ready": shell.link.node, "mavlink": str(shell.udp.endpoint),
                          "local": f"{host}:{port}"}), flush=True)
        shell.run(stop)
        print(json.dumps(shell.summary()), flush=True)
    return 0


def start(args: argparse.Namespace, host: Host, stack: ExitStack) -> AgentShell:
    """The aerial agent on the host's clock (sim)."""
    shell = _shell(args, host, stack)
    shell.start()
    stack.callback(shell.stop)
    return shell
