"""A python-can bus shared by processes on one machine, over UDP on 127.0.0.1.

This kernel has no SocketCAN (no vcan), python-can's `virtual` bus works only inside one
process, and `udp_multicast` sends datagrams off the machine. This bus needs no root and no
hub: each member binds its own loopback UDP port and records it in a directory per channel
(`$MINICITY_CAN_DIR/<channel>/`, default under /tmp); a frame is sent to every other member, as
a CAN bus delivers every frame to every node. Channels are isolated from each other (one per
car). Registered as python-can interface `minicity` (entry point `can.interface`), so
`can.Bus(interface="minicity", channel="car07")`, `python -m can.viewer -i minicity -c car07`
and `python -m can.logger -i minicity -c car07` all work. A member that vanished without
closing, or a malformed datagram, is reported (logged and counted), never fatal.
"""

from __future__ import annotations

import contextlib
import errno
import logging
import os
import re
import socket
import struct
import time
from pathlib import Path
from typing import Any

import can
from can.typechecking import AutoDetectedConfig

log = logging.getLogger("minicity.canbus")

_MAGIC = b"MCAN"
_HEADER = struct.Struct("<4sBBBBId")  # magic, version, flags, dlc, data length, id, timestamp
_VERSION = 1
_EXT, _RTR, _ERR, _FD, _BRS, _ESI = (1 << i for i in range(6))
_CHANNEL = re.compile(r"^[A-Za-z0-9_.\-]{1,64}$")
_REFRESH_S = 0.05  # how often the member list is re-read


def bus_dir() -> Path:
    return Path(os.environ.get("MINICITY_CAN_DIR", f"/tmp/minicity-can-{os.getuid()}"))


def pack(msg: can.Message) -> bytes:
    """A CAN frame as one datagram (transport framing, not a CAN payload encoding)."""
    flags = (
        (_EXT if msg.is_extended_id else 0) | (_RTR if msg.is_remote_frame else 0)
        | (_ERR if msg.is_error_frame else 0) | (_FD if msg.is_fd else 0)
        | (_BRS if msg.bitrate_switch else 0) | (_ESI if msg.error_state_indicator else 0)
    )
    data = bytes(msg.data)
    return _HEADER.pack(_MAGIC, _VERSION, flags, msg.dlc, len(data), msg.arbitration_id,
                        msg.timestamp) + data


def unpack(datagram: bytes, channel: str) -> can.Message:
    """The frame in a datagram; ValueError if it is not one."""
    if len(datagram) < _HEADER.size:
        raise ValueError(f"datagram of {len(datagram)} bytes is shorter than a frame header")
    magic, version, flags, dlc, n, arb, stamp = _HEADER.unpack_from(datagram)
    if magic != _MAGIC or version != _VERSION:
        raise ValueError("not a minicity CAN datagram")
    data = datagram[_HEADER.size :]
    if len(data) != n or n > (64 if flags & _FD else 8):
        raise ValueError(f"data length {len(data)} does not match header ({n})")
    if arb >= (1 << 29 if flags & _EXT else 1 << 11):
        raise ValueError(f"arbitration id {arb:#x} out of range")
    return can.Message(
        timestamp=stamp, arbitration_id=arb, is_extended_id=bool(flags & _EXT),
        is_remote_frame=bool(flags & _RTR), is_error_frame=bool(flags & _ERR),
        is_fd=bool(flags & _FD), bitrate_switch=bool(flags & _BRS),
        error_state_indicator=bool(flags & _ESI), dlc=dlc, data=data, channel=channel,
        is_rx=True,
    )


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class LoopbackBus(can.BusABC):
    """One member of a loopback CAN bus; `channel` names the bus (e.g. `car07`)."""

    def __init__(self, channel: Any = "can0", receive_own_messages: bool = False,
                 **kwargs: Any) -> None:
        name = str(channel)
        if not _CHANNEL.match(name):
            raise can.CanInitializationError(
                f"channel {name!r}: use letters, digits, '_', '.', '-' (up to 64)")
        super().__init__(channel=name, **kwargs)
        self.channel_info = f"minicity loopback CAN bus {name}"
        self._name = name
        self._own = receive_own_messages
        self._dir = bus_dir() / name
        self._dir.mkdir(parents=True, exist_ok=True)
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind(("127.0.0.1", 0))
        self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        self._port = self._sock.getsockname()[1]
        self._me = self._dir / f"{self._port}"
        self._me.write_text(str(os.getpid()))
        self._peers: list[tuple[str, int]] = []
        self._checked = 0.0
        self._dir_mtime = -1.0
        self.rx_errors = 0  # malformed datagrams received
        self.peers_gone = 0  # members that vanished without closing
        self._open = True

    def fileno(self) -> int:
        return self._sock.fileno()

    def _members(self) -> list[tuple[str, int]]:
        now = time.monotonic()
        if now - self._checked < _REFRESH_S:
            return self._peers
        self._checked = now
        try:
            mtime = self._dir.stat().st_mtime
        except FileNotFoundError:
            self._dir.mkdir(parents=True, exist_ok=True)
            self._me.write_text(str(os.getpid()))
            mtime = -2.0
        if mtime == self._dir_mtime:
            return self._peers
        self._dir_mtime = mtime
        peers = []
        for entry in self._dir.iterdir():
            if entry.name == self._me.name:
                continue
            try:
                port, pid = int(entry.name), int(entry.read_text() or 0)
            except (ValueError, OSError):
                continue
            if pid and not _alive(pid):
                self.peers_gone += 1
                log.warning("%s: member on port %d (pid %d) is gone; removed", self._name, port,
                            pid)
                with contextlib.suppress(FileNotFoundError):
                    entry.unlink()
                continue
            peers.append(("127.0.0.1", port))
        self._peers = peers
        return peers

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if not self._open:
            raise can.CanOperationError("bus is closed")
        if not msg.timestamp:
            msg.timestamp = time.time()
        datagram = pack(msg)
        for addr in self._members():
            try:
                self._sock.sendto(datagram, addr)
            except OSError as exc:
                if exc.errno not in (errno.ECONNREFUSED, errno.ENOBUFS, errno.EAGAIN):
                    raise can.CanOperationError(f"send to {addr}: {exc}") from exc
        if self._own:
            self._sock.sendto(datagram, ("127.0.0.1", self._port))

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        deadline = None if timeout is None else time.monotonic() + timeout
        while self._open:
            remaining = None if deadline is None else max(0.0, deadline - time.monotonic())
            self._sock.settimeout(remaining)
            try:
                datagram = self._sock.recv(4096)
            except (TimeoutError, BlockingIOError):  # a timeout of 0 makes the socket non-blocking
                return None, False
            except OSError as exc:
                if not self._open:
                    break
                raise can.CanOperationError(f"receive: {exc}") from exc
            try:
                return unpack(datagram, self._name), False
            except ValueError as exc:
                self.rx_errors += 1
                if self.rx_errors in (1, 10, 100) or self.rx_errors % 1000 == 0:
                    log.warning("%s: dropped malformed datagram (%d so far): %s", self._name,
                                self.rx_errors, exc)
            if deadline is not None and time.monotonic() >= deadline:
                return None, False
        return None, False

    def shutdown(self) -> None:
        if not self._open:
            return
        self._open = False
        super().shutdown()
        with contextlib.suppress(FileNotFoundError):
            self._me.unlink()
        self._sock.close()

    @staticmethod
    def _detect_available_configs() -> list[AutoDetectedConfig]:
        root = bus_dir()
        names = sorted(p.name for p in root.iterdir()) if root.is_dir() else []
        return [{"interface": "minicity", "channel": n} for n in names]
