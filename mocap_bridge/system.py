"""The `motioncapture` source: a real capture system through PyPI `motioncapture`.

The library's calls block without releasing the GIL, so they run in a reader process of their
own (`mocap_bridge.reader`) that hands frames over a Unix socket pair. This side maps the
system's body names to vehicle ids, numbers the frames (the Python binding exposes neither
the system's frame number nor its timestamp: a frame is stamped when the reader receives it,
minus the configured latency estimate), and watches the reader: one that does not connect in
`connect_timeout_s` (libmotioncapture's connect can wait forever for a silent server), stops
delivering for `stall_timeout_s`, or exits, is replaced after `restart_delay_s`.
"""

from __future__ import annotations

import importlib.util
import json
import logging
import select
import socket
import subprocess
import sys
import time
from typing import TYPE_CHECKING, ClassVar

import msgspec

from minicity.errors import InputError
from minicity.ratelog import RateLimitedLog
from mocap_bridge.config import BridgeConfig, SourceKind
from mocap_bridge.observation import Frame, Observation
from mocap_bridge.reader import MAX_MESSAGE_BYTES, ReaderFrame, ReaderStatus, decoder
from mocap_bridge.source import PoseSource

if TYPE_CHECKING:
    from minicity.link import Link

log = logging.getLogger("mocap_bridge.system")

SYSTEM_COUNTERS = (
    "frames",  # frames received from the reader
    "poses",  # body poses in them that map to a configured body
    "unknown_names",  # body poses of names no body maps
    "bad_messages",  # undecodable messages from the reader
    "starts",  # reader processes started
    "restarts",  # … of them replacing one that failed
    "errors",  # connect errors the library reported
)


def backend_options(cfg: BridgeConfig) -> dict[str, str]:
    """libmotioncapture's options: strings, booleans as it reads them ("true"/"false")."""
    opts: dict[str, str] = {}
    if cfg.system.hostname:
        opts["hostname"] = cfg.system.hostname
    for k, v in cfg.system.options.items():
        opts[k] = ("true" if v else "false") if isinstance(v, bool) else str(v)
    return opts


class _Reader:
    """One reader child process and the parent's end of its socket."""

    def __init__(self, system_type: str, options: dict[str, str]) -> None:
        parent, child = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        self.sock = parent
        argv = [
            sys.executable, "-m", "mocap_bridge.reader",
            "--fd", str(child.fileno()),
            "--type", system_type,
            "--options", json.dumps(options),
        ]
        try:
            self.proc = subprocess.Popen(
                argv,
                pass_fds=(child.fileno(),),
                stdin=subprocess.DEVNULL,
                stdout=sys.stderr.fileno(),
            )
        finally:
            child.close()
        self.started_ns = time.time_ns()
        self.connected = False

    def stop(self) -> None:
        self.sock.close()
        if self.proc.poll() is None:
            self.proc.kill()  # blocked inside the library: only a signal ends it
        self.proc.wait()


class SystemSource(PoseSource):
    kind: ClassVar[SourceKind] = "motioncapture"

    def __init__(self, cfg: BridgeConfig, link: Link | None = None) -> None:
        super().__init__(cfg, link)  # type: ignore[arg-type]
        if importlib.util.find_spec("motioncapture") is None:
            raise InputError("configuration", "system.type",
                             "needs the motioncapture package (pip install motioncapture)")
        self._ids = {b.system_name: b.id for b in cfg.physical()}
        self._latency_ns = round(cfg.system.latency_ms * 1e6)
        self._options = backend_options(cfg)
        self._counts = dict.fromkeys(SYSTEM_COUNTERS, 0)
        self._ratelog = RateLimitedLog(log)
        self._frame = 0  # our frame numbers: monotonic across reader restarts
        self._last_frame_ns = 0
        self._restart_at_ns = 0
        self._reader: _Reader | None = None
        self._start()

    # --- the reader's life ---------------------------------------------------------------
    def _start(self) -> None:
        self._counts["starts"] += 1
        self._reader = _Reader(self.cfg.system.type, self._options)
        log.info("reader started (pid %d): %s %s", self._reader.proc.pid,
                 self.cfg.system.type, self._options)

    def _replace(self, why: str) -> None:
        """Stop the reader now; a new one starts after the restart delay."""
        if self._reader is None:
            return
        self._ratelog.warning(f"restart:{why}", "motion-capture reader: %s; restarting", why)
        self._reader.stop()
        self._reader = None
        self._restart_at_ns = time.time_ns() + round(self.cfg.system.restart_delay_s * 1e9)

    def _watch(self, now_ns: int) -> None:
        r = self._reader
        sys_cfg = self.cfg.system
        if r is None:
            if now_ns >= self._restart_at_ns:
                self._counts["restarts"] += 1
                self._start()
            return
        code = r.proc.poll()
        if code is not None:
            self._drain(r, now_ns)  # what it said before it went (an error, say)
            self._replace(f"exited with code {code}")
        elif not r.connected and now_ns - r.started_ns > sys_cfg.connect_timeout_s * 1e9:
            self._replace(f"not connected after {sys_cfg.connect_timeout_s:g} s")
        elif r.connected and now_ns - max(self._last_frame_ns, r.started_ns) > (
            sys_cfg.stall_timeout_s * 1e9
        ):
            self._replace(f"no frame for {sys_cfg.stall_timeout_s:g} s")

    @property
    def connected(self) -> bool:
        return self._reader is not None and self._reader.connected

    # --- data ----------------------------------------------------------------------------
    def next_event_ns(self) -> int | None:
        if self._reader is None:
            return self._restart_at_ns
        return None

    def wait(self, deadline_ns: int) -> None:
        delay = (deadline_ns - time.time_ns()) * 1e-9
        if self._reader is None:
            super().wait(deadline_ns)
        elif delay > 0:
            select.select([self._reader.sock], [], [], delay)

    def poll(self, now_ns: int) -> list[Frame]:
        """The reader's frames, available now (the system's latency has passed already)."""
        out: list[Frame] = []
        if self._reader is not None:
            self._drain(self._reader, now_ns, out)
        self._watch(now_ns)
        return out

    def _drain(self, r: _Reader, now_ns: int, out: list[Frame] | None = None) -> None:
        while True:
            try:
                payload = r.sock.recv(MAX_MESSAGE_BYTES, socket.MSG_DONTWAIT)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return
            if not payload:
                return  # the reader closed its end
            try:
                msg = decoder.decode(payload)
            except msgspec.DecodeError:
                self._counts["bad_messages"] += 1
                continue
            if isinstance(msg, ReaderStatus):
                self._on_status(r, msg)
            elif out is not None:
                out.append(Frame(now_ns, self._on_frame(msg)))

    def _on_status(self, r: _Reader, msg: ReaderStatus) -> None:
        if msg.state == "connected":
            r.connected = True
            log.info("motion-capture system connected (%s)", self.cfg.system.type)
        elif msg.state == "error":
            self._counts["errors"] += 1
            self._ratelog.warning("connect", "motion-capture connect failed: %s", msg.detail)

    def _on_frame(self, msg: ReaderFrame) -> list[Observation]:
        c = self._counts
        out: list[Observation] = []
        c["frames"] += 1
        self._frame += 1
        self._last_frame_ns = msg.recv_ns
        capture = msg.recv_ns - self._latency_ns
        for name, x, y, z, qx, qy, qz, qw in msg.bodies:
            body = self._ids.get(name)
            if body is None:
                c["unknown_names"] += 1
                self._ratelog.warning(f"name:{name}", "no body maps system name %r", name)
                continue
            c["poses"] += 1
            out.append(
                Observation(
                    body, self._frame, capture, self._latency_ns, x, y, z, qx, qy, qz, qw, "real"
                )
            )
        return out

    def counters(self) -> tuple[dict[str, int], dict[str, int]]:
        return {}, dict(self._counts)

    def _close(self) -> None:
        if self._reader is not None:
            self._reader.stop()
            self._reader = None
