"""MAVLink 2 over UDP, both ends of a drone's link: the vehicle's `udpin`, the ground's `udpout`.

Endpoints are written as pymavlink's connection strings: `udpin:HOST:PORT` binds and talks to
whoever sends to it (the vehicle side: it learns its peers from their packets, so the ground
side must speak first), `udpout:HOST:PORT` sends to a fixed address and hears the replies
(the ground side). A `udpin` end answers every peer heard within `peer_timeout_s`, so a
ground station (QGroundControl, MAVProxy) can sit beside the aerial agent.

Each datagram is parsed on its own with pymavlink's parser (ardupilotmega dialect), so bytes
that are not MAVLink spoil only their own datagram: they are counted (`bad`) and dropped, and
never learned as a peer. Sending is thread-safe. A context manager; closing twice is safe.
"""

from __future__ import annotations

import logging
import socket
import threading
import time
from dataclasses import dataclass
from typing import Any, Literal

from pymavlink.dialects.v20 import ardupilotmega as mav

from minicity.clock import Clock
from minicity.ratelog import RateLimitedLog

log = logging.getLogger("minicity.mavlink")
MAX_DATAGRAM = 4096  # [B] read at most this much of a datagram (more: it is not MAVLink)
DATAGRAM_BYTES = 1200  # [B] messages sent together fill datagrams up to this (below any MTU)
NS = 1_000_000_000
# Drone d's vehicle end listens on 127.0.0.1:(PORT_BASE + d) unless told otherwise: one port per
# drone, deterministic, and clear of 14550 (where QGroundControl and MAVProxy listen) and of
# 14540–14549 (PX4's offboard ports).
PORT_BASE = 14560

Address = tuple[str, int]


@dataclass(frozen=True, slots=True)
class Endpoint:
    mode: Literal["udpin", "udpout"]
    host: str
    port: int

    def __str__(self) -> str:
        return f"{self.mode}:{self.host}:{self.port}"


def default_endpoint(mode: Literal["udpin", "udpout"], drone: int) -> Endpoint:
    """Both ends' default for drone `drone`: 127.0.0.1:(PORT_BASE + drone)."""
    return Endpoint(mode, "127.0.0.1", PORT_BASE + drone)


def parse_endpoint(text: str) -> Endpoint:
    """`udpin:HOST:PORT` or `udpout:HOST:PORT`; ValueError saying what is wrong."""
    parts = text.split(":")
    if len(parts) != 3 or parts[0] not in ("udpin", "udpout"):
        raise ValueError(f"{text!r}: expected udpin:HOST:PORT or udpout:HOST:PORT")
    mode, host, port = parts
    try:
        number = int(port)
    except ValueError:
        raise ValueError(f"{text!r}: port {port!r} is not a number") from None
    if not 0 <= number <= 65535 or (mode == "udpout" and number == 0):
        raise ValueError(f"{text!r}: port {number} out of range")
    return Endpoint(mode, host or "127.0.0.1", number)  # type: ignore[arg-type]


class MavlinkUdp:
    """One MAVLink UDP socket with its counters."""

    def __init__(self, endpoint: Endpoint, src_system: int, src_component: int,
                 peer_timeout_s: float = 10.0, max_peers: int = 8,
                 sock: Any = None, clock: Clock | None = None) -> None:
        """`sock`: an unbound datagram socket to use (sim's in-process one), `clock` the
        process's (default: a UDP socket of its own, and the wall clock)."""
        self.endpoint = endpoint
        self.src_system = src_system
        self.src_component = src_component
        self._peer_timeout_ns = int(peer_timeout_s * NS)
        self._max_peers = max_peers
        self._peers: dict[Address, int] = {}  # udpin: address → last heard (Unix ns)
        self._lock = threading.Lock()
        self._encoder = mav.MAVLink(None, srcSystem=src_system, srcComponent=src_component)
        self.ratelog = RateLimitedLog(log)
        self.rx_datagrams = 0
        self.rx_messages = 0
        # tx counts datagrams sent (one may hold several messages)
        self.bad = 0  # datagrams holding anything but whole, valid MAVLink packets
        self.unknown = 0  # valid packets of messages outside the dialect
        self.tx = 0
        self.tx_errors = 0
        self.closed = False
        self._now = clock.now_ns if clock is not None else time.time_ns
        self.sock = sock if sock is not None else socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            if endpoint.mode == "udpin":
                self.sock.bind((endpoint.host, endpoint.port))
                self._remote: Address | None = None
            else:
                local = "127.0.0.1" if endpoint.host.startswith("127.") else "0.0.0.0"
                self.sock.bind((local, 0))
                self._remote = (socket.gethostbyname(endpoint.host), endpoint.port)
        except OSError:
            self.sock.close()
            raise
        self.sock.setblocking(False)

    @property
    def local_address(self) -> Address:
        host, port = self.sock.getsockname()[:2]
        return str(host), int(port)

    def fileno(self) -> int:
        return self.sock.fileno()

    def peers(self, now_ns: int | None = None) -> list[Address]:
        """Where `send` goes: the udpout address, or the udpin peers heard recently."""
        if self._remote is not None:
            return [self._remote]
        now = self._now() if now_ns is None else now_ns
        with self._lock:
            return [a for a, t in self._peers.items() if now - t <= self._peer_timeout_ns]

    def send(self, *msgs: mav.MAVLink_message) -> None:
        """Pack (this end's system, component and sequence numbers) and send to every peer.

        Messages sent together share datagrams of up to DATAGRAM_BYTES, as ArduPilot's UDP
        links fill theirs: one wake-up at the receiver instead of one per message.
        """
        targets = self.peers()
        if not targets or not msgs:
            return
        datagrams: list[bytes] = []
        with self._lock:
            chunk = b""
            for msg in msgs:
                buf = msg.pack(self._encoder)
                self._encoder.seq = (self._encoder.seq + 1) % 256
                if chunk and len(chunk) + len(buf) > DATAGRAM_BYTES:
                    datagrams.append(chunk)
                    chunk = b""
                chunk += buf
            datagrams.append(chunk)
        for addr in targets:
            for data in datagrams:
                try:
                    self.sock.sendto(data, addr)
                    self.tx += 1
                except OSError as exc:
                    self.tx_errors += 1
                    self.ratelog.warning("tx", "MAVLink send to %s:%d failed: %s", *addr, exc)

    def receive(self, now_ns: int | None = None) -> list[tuple[mav.MAVLink_message, Address]]:
        """Every message waiting on the socket now (never blocks)."""
        out: list[tuple[mav.MAVLink_message, Address]] = []
        while True:
            try:
                data, addr = self.sock.recvfrom(MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                return out
            except OSError as exc:  # e.g. an ICMP error surfacing on the socket
                self.ratelog.warning("rx", "MAVLink receive failed: %s", exc)
                return out
            self.rx_datagrams += 1
            msgs = self._parse(data, addr)
            if msgs and self._remote is None:
                self._learn(addr, self._now() if now_ns is None else now_ns)
            out.extend((m, addr) for m in msgs)

    def _parse(self, data: bytes, addr: Address) -> list[mav.MAVLink_message]:
        parser = mav.MAVLink(None, srcSystem=self.src_system, srcComponent=self.src_component)
        parser.robust_parsing = True
        try:
            parsed = parser.parse_buffer(data) or []
        except Exception as exc:  # pymavlink raises on some malformed packets
            self._bad(addr, f"parser error: {exc}")
            return []
        good = [m for m in parsed if not isinstance(m, mav.MAVLink_bad_data)]
        if len(good) != len(parsed) or parser.buf_len() > 0 or not good:
            self._bad(addr, f"{len(data)} bytes that are not whole MAVLink packets")
        known = []
        for m in good:
            if isinstance(m, mav.MAVLink_unknown):
                self.unknown += 1
            else:
                known.append(m)
        self.rx_messages += len(known)
        return known

    def _bad(self, addr: Address, what: str) -> None:
        self.bad += 1
        self.ratelog.warning("bad", "dropped a datagram from %s:%d: %s", addr[0], addr[1], what)

    def _learn(self, addr: Address, now_ns: int) -> None:
        with self._lock:
            if addr not in self._peers and len(self._peers) >= self._max_peers:
                oldest = min(self._peers, key=self._peers.__getitem__)
                del self._peers[oldest]
            self._peers[addr] = now_ns

    def counters(self) -> dict[str, int]:
        return {"rx_datagrams": self.rx_datagrams, "rx_messages": self.rx_messages,
                "bad": self.bad, "unknown": self.unknown, "tx": self.tx,
                "tx_errors": self.tx_errors}

    def __enter__(self) -> MavlinkUdp:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            self.sock.close()
