"""`minicity mocap CONFIG`: the motion-capture bridge process.

A thin shell: it loads the config, opens the link and the source the config names, and runs
one loop — wait for the source's next event, take what is ready, let the core
(`mocap_bridge.bridge`) accept or refuse each pose, publish the accepted ones on
`mocap/{body}` (and, decimated, as Foxglove poses and transforms on `viz/pose/{body}` and
`viz/tf/{body}`), and publish the health report on `health/mocap/{id}`. It prints one JSON
line when ready and one with its counters when it stops (SIGINT/SIGTERM or `--duration`).
In `--mode sim` (`start`) the same shell is stepped by the virtual clock instead of its loop.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import threading
from collections import deque
from contextlib import ExitStack
from dataclasses import dataclass
from typing import Any

import msgspec

from minicity.arguments import Integer, Real, in_file
from minicity.clock import Timer
from minicity.config import add_link_args, convert, link_config, load_file
from minicity.errors import InputError
from minicity.host import Host
from minicity.link import Link, Publisher, put_burst
from minicity.shell import setup_logging, stop_event
from mocap_bridge.bridge import BridgeCore
from mocap_bridge.config import BridgeConfig, check
from mocap_bridge.messages import frame_transform, mocap_pose, pose_in_frame
from mocap_bridge.observation import Frame, Observation
from mocap_bridge.scene import SceneBuilder
from mocap_bridge.source import BACKENDS, PoseSource, open_source
from schemas import codec
from schemas.keys import MOCAP, MOCAP_HEALTH, SCENE, VIZ_POSE, VIZ_TF, check_chunk
from schemas.mocap import MocapHealth
from schemas.vehicle import MocapPose, MocapScene

log = logging.getLogger("mocap_bridge")

_IDLE_NS = 20_000_000  # [ns] longest wait when no event is due (to notice a stop)
# After a frame's poses are out, the work nobody waits for (bookkeeping, Foxglove twins, scene,
# health) waits this long: on one machine the poses' delivery needs the CPUs first
# (docs/mocap.md). It never waits longer than _MAX_HOLD_NS, however often frames come.
_DELIVERY_NS = 1_500_000
_MAX_HOLD_NS = 20_000_000
# A release is slept for until this long before it, then waited for awake: a sleeping process
# on this VM wakes 0.09 ms late at the median, 0.17 ms at p99; awake, 0.5 µs (1.5 % of a core
# at 100 frames/s; docs/mocap.md).
_SPIN_NS = 150_000
# A held frame's poses are encoded stamped with its release; one sent later than this after it
# is encoded again, stamped as it leaves.
_RESTAMP_NS = 50_000

def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("config", type=in_file,
                        help="bridge config file (YAML): bodies, source, camera model")
    parser.add_argument("--source", choices=sorted(BACKENDS),
                        help="override the config's source")
    parser.add_argument("--rate", type=Real(above=0, hi=1000), metavar="HZ",
                        help="emulated camera clock [Hz]")
    parser.add_argument("--system-type", metavar="TYPE",
                        help="motioncapture backend: vicon, optitrack, qualisys, vrpn, mock, …")
    parser.add_argument("--hostname", help="the real system's address")
    parser.add_argument("--latency-ms", type=Real(0, 1000), metavar="MS",
                        help="emulated latency [ms]")
    parser.add_argument("--seed", type=Integer(0), help="emulation seed")
    parser.add_argument("--duration", type=Real(0), default=0.0, metavar="S",
                        help="stop after S seconds (default: run until SIGINT/SIGTERM)")
    parser.add_argument("--id", default="mocap", help="bridge id: alive/mocap/<id>, "
                        "health/mocap/<id> (default mocap)")
    parser.add_argument("-v", "--verbose", action="store_true")
    add_link_args(parser)


def load_config(args: argparse.Namespace) -> BridgeConfig:
    """The config file with the command line's overrides; InputError naming file and field."""
    try:
        check_chunk(args.id, "id")
    except ValueError as exc:
        raise InputError("argument --id", "", str(exc)) from None
    cfg = load_file(args.config, BridgeConfig)
    data: dict[str, Any] = msgspec.to_builtins(cfg)
    overrides = {
        ("source",): args.source,
        ("rate_hz",): args.rate,
        ("system", "type"): args.system_type,
        ("system", "hostname"): args.hostname,
        ("emulation", "latency_ms"): args.latency_ms,
        ("emulation", "seed"): args.seed,
    }
    given = {path: v for path, v in overrides.items() if v is not None}
    for path, value in given.items():
        node = data
        for part in path[:-1]:
            node = node.setdefault(part, {})
        node[path[-1]] = value
    where = f"{args.config} (with command-line overrides)" if given else str(args.config)
    return check(convert(data, BridgeConfig, where), where)


@dataclass(slots=True)
class _Outgoing:
    """A frame's accepted poses (encoded already if the frame is held) and encoded Foxglove
    twins, to send on release."""

    release_ns: int
    held: bool  # released later than prepared: its poses are encoded already
    poses: list[tuple[Observation, MocapPose, bytes]]
    viz: list[tuple[Publisher[Any], bytes]]
    sent_ns: int = 0


class BridgeShell:
    """Publishers per body, the loop, and the health report; the decisions are the core's."""

    def __init__(self, cfg: BridgeConfig, link: Link, source: PoseSource) -> None:
        self.cfg = cfg
        self.link = link
        self.source = source
        self.clock = link.clock
        self._now = link.clock.now_ns
        self.core = BridgeCore(cfg)
        self._pose: dict[str, Publisher[MocapPose]] = {}
        self._viz_pose: dict[str, Publisher[Any]] = {}
        self._viz_tf: dict[str, Publisher[Any]] = {}
        self._viz_every: dict[str, tuple[int, int]] = {}  # body → (every n-th frame, offset)
        for i, b in enumerate(cfg.bodies):
            self._pose[b.id] = link.publisher(MOCAP, body=b.id)
            if cfg.viz.rate_hz > 0:
                self._viz_pose[b.id] = link.publisher(VIZ_POSE, body=b.id)
                self._viz_tf[b.id] = link.publisher(VIZ_TF, body=b.id)
                nominal = cfg.system_rate_hz if cfg.origin_of(b) == "physical" else cfg.rate_hz
                every = max(1, round(nominal / cfg.viz.rate_hz))
                self._viz_every[b.id] = (every, i % every)  # staggered: a few bodies a frame
        self._health: Publisher[MocapHealth] = link.publisher(MOCAP_HEALTH, bridge=link.id)
        self._scene: Publisher[MocapScene] = link.publisher(SCENE, bridge=link.id)
        self._scene_period_ns = round(1e9 / cfg.scene_hz) if cfg.scene_hz > 0 else 0
        self._next_scene_ns = 0
        self._scene_builder = SceneBuilder()
        self._health_period_ns = round(1e9 / cfg.health.publish_hz)
        self._outgoing: deque[_Outgoing] = deque()  # prepared frames, in release order
        self._sent: deque[_Outgoing] = deque()  # sent frames, their bookkeeping to come
        self._quiet_ns = 0  # the poses sent last are delivered by then
        self._next_health_ns = 0
        self._timer: Timer | None = None
        self.last_health: MocapHealth | None = None

    def step(self, now_ns: int) -> int:
        """Send the frames released by now, then prepare what the source has (a frame due
        already goes out at once); the poses sent. Sending first: an exposure due at the same
        time would make the release late by the work on it."""
        n = 0
        while self._outgoing and self._outgoing[0].release_ns <= now_ns:
            n += self._send(self._outgoing.popleft(), now_ns)
        for frame in self.source.poll(now_ns):
            out = self._prepare(frame, now_ns)
            if not out.held:  # a real system's frame: available already
                n += self._send(out, now_ns)
            elif out.poses:  # the camera's frames come in release order
                self._outgoing.append(out)
        if self._sent and now_ns >= self.quiet_from(self._sent[0].sent_ns):
            self._after_sending()
        if (self._scene_period_ns and self._scene_builder.latest
                and now_ns >= self.quiet_from(self._next_scene_ns)):
            self._next_scene_ns = now_ns + self._scene_period_ns
            self._scene.put(self._scene_builder.message(self._scene.header()))
        return n

    def quiet_from(self, due_ns: int) -> int:
        """When work due at `due_ns` may run: once the last poses are delivered, or once it
        has waited _MAX_HOLD_NS."""
        return max(due_ns, min(self._quiet_ns, due_ns + _MAX_HOLD_NS))

    def next_event_ns(self) -> int | None:
        """The source's next event, the next release or the end of the delivery of the last
        poses (if work waits for it), whichever is first."""
        times = [self.source.next_event_ns()]
        if self._outgoing:
            times.append(self._outgoing[0].release_ns)
        if self._sent:
            times.append(self.quiet_from(self._sent[0].sent_ns))
        due = [t for t in times if t is not None]
        return min(due) if due else None

    def _prepare(self, frame: Frame, now_ns: int) -> _Outgoing:
        """Judge, build and encode a frame's messages while it is held: on release only the
        `put`s are left, so the last body's pose is not late for the work on the others'."""
        encode = codec.encode
        at = max(now_ns, frame.release_ns)  # the poses are judged as of their sending
        out = _Outgoing(frame.release_ns, frame.release_ns > now_ns, [], [])
        frame_id = self.cfg.viz.frame_id
        for obs in frame.observations:
            if not self.core.accept(obs, at):
                continue
            pose = mocap_pose(obs, self._pose[obs.body].header(frame.release_ns))
            out.poses.append((obs, pose, encode(pose) if out.held else b""))
            every = self._viz_every.get(obs.body)
            if every and obs.frame % every[0] == every[1]:
                out.viz.append((self._viz_pose[obs.body], encode(pose_in_frame(obs, frame_id))))
                out.viz.append((self._viz_tf[obs.body], encode(frame_transform(obs, frame_id))))
        return out

    def _send(self, out: _Outgoing, now_ns: int) -> int:
        """The poses, back to back; their bookkeeping and Foxglove twins come after their
        delivery (`_after_sending`). A held frame's poses were encoded during the hold, stamped
        with the release; one sent late (a late wake-up), or not held (a real system's frame),
        is encoded now, stamped now."""
        pubs = self._pose
        sent_ns = self._now()
        if out.held and sent_ns - out.release_ns <= _RESTAMP_NS:
            burst = [(pubs[obs.body], payload) for obs, _, payload in out.poses]
        else:
            burst = []
            for obs, pose, _ in out.poses:
                pose.header = msgspec.structs.replace(pose.header, stamp_ns=sent_ns)
                burst.append((pubs[obs.body], codec.encode(pose)))
        put_burst(burst)
        out.sent_ns = now_ns
        self._sent.append(out)
        self._quiet_ns = self._now() + _DELIVERY_NS
        return len(out.poses)

    def _after_sending(self) -> None:
        """What nobody waits for, of every frame sent: the health monitor's and the scene's
        bookkeeping, and the Foxglove twins."""
        while self._sent:
            out = self._sent.popleft()
            for obs, _, _ in out.poses:
                self.core.published(obs, out.sent_ns)
                self._scene_builder.add(obs)
            put_burst(out.viz)

    def publish_health(self) -> MocapHealth:
        self._after_sending()  # the report counts every frame sent
        truth, system = self.source.counters()
        msg, changes = self.core.report(self._health.header(), self.source.connected, truth, system)
        self._health.put(msg)
        by_status: dict[str, list[str]] = {}
        for body, old, new in changes:
            by_status.setdefault("first" if old == "waiting" else new, []).append(body)
        by_body = {b.body: b for b in msg.bodies}
        for status, bodies in by_status.items():  # one line per status, however many bodies
            h = by_body[bodies[0]]
            more = len(bodies) - 8
            named = ", ".join(bodies[:8]) + (f" and {more} more" if more > 0 else "")
            if status == "first":
                log.info("%s: first frames", named)
            elif status == "ok":
                log.info("%s: ok again (%.1f Hz)", named, h.rate_hz)
            elif status != "waiting":
                self.link.ratelog.warning(
                    f"health:{status}", "%s: %s (%.1f Hz of %.0f nominal, last frame %.0f ms ago)",
                    named, status, h.rate_hz, h.nominal_hz, h.age_ms,
                )
        self.last_health = msg
        return msg

    def _health_due(self, now_ns: int) -> None:
        if now_ns >= self.quiet_from(self._next_health_ns):
            self.publish_health()
            self._next_health_ns += self._health_period_ns
            if self._next_health_ns < now_ns:  # fell behind: no burst of catch-up reports
                self._next_health_ns = now_ns + self._health_period_ns

    def run(self, stop: threading.Event, duration_s: float) -> None:
        """The wall clock's driver (`hil`): wait on the source for its data or the next event,
        awake (spinning) for the last `_SPIN_NS` before a release, then step."""
        now = self._now()
        end_ns = now + round(duration_s * 1e9) if duration_s > 0 else 0
        self._next_health_ns = now
        while not stop.is_set():
            now = self._now()
            if end_ns and now >= end_ns:
                break
            deadline = min(now + _IDLE_NS, self.quiet_from(self._next_health_ns))
            due = self.next_event_ns()
            if due is not None:
                deadline = min(deadline, due)
            if end_ns:
                deadline = min(deadline, end_ns)
            release = self._outgoing[0].release_ns if self._outgoing else None
            if deadline == release:
                self.source.wait(deadline - _SPIN_NS)
                if deadline - self._now() <= _SPIN_NS:  # not woken early for data
                    while self._now() < deadline:
                        pass
            else:
                self.source.wait(deadline)
            now = self._now()
            self.step(now)
            self._health_due(now)

    def start(self) -> None:
        """The clock's driver (`sim`, where the source is timed only, as an emulated camera
        is): a call at each event the source, the releases and the health report have due."""
        self._next_health_ns = self._now()
        self._wake()

    def stop(self) -> None:
        if self._timer is not None:
            self._timer.cancel()

    def _wake(self) -> None:
        now = self._now()
        self.step(now)
        self._health_due(now)
        due = self.quiet_from(self._next_health_ns)
        if (event := self.next_event_ns()) is not None:
            due = min(due, event)
        self._timer = self.clock.call_at(max(due, now + 1), self._wake)

    def summary(self) -> dict[str, Any]:
        msg = self.publish_health()
        return {
            "node": self.link.node,
            "source": msg.source,
            "connected": msg.connected,
            "published": self.core.accepted,
            "rejected": msg.rejected,
            "truth": msg.truth,
            "system": msg.system,
            "bodies": {b.body: msgspec.to_builtins(b) for b in msg.bodies},
        }


def run(args: argparse.Namespace) -> int:
    setup_logging(args.verbose)
    cfg = load_config(args)
    stop = stop_event()
    with Link(link_config(args), "mocap", args.id) as link, open_source(cfg, link) as source:
        shell = BridgeShell(cfg, link, source)
        link.ready()
        ready = {"ready": link.node, "source": cfg.source, "bodies": len(cfg.bodies)}
        sys.stdout.write(json.dumps(ready) + "\n")
        sys.stdout.flush()
        shell.run(stop, args.duration)
        sys.stdout.write(json.dumps(shell.summary()) + "\n")
        sys.stdout.flush()
    return 0


def start(args: argparse.Namespace, host: Host, stack: ExitStack) -> BridgeShell:
    """The bridge on the host's clock (`sim`): an emulated source only, timed by the clock."""
    cfg = load_config(args)
    if cfg.source != "emulated":
        raise InputError(args.config, "source", f"{cfg.source!r} needs a real capture system: "
                         "only `emulated` runs on a virtual clock")
    link = stack.enter_context(host.link(link_config(args), "mocap", args.id))
    source = stack.enter_context(open_source(cfg, link))
    shell = BridgeShell(cfg, link, source)
    link.ready()
    shell.start()
    stack.callback(shell.stop)
    return shell
