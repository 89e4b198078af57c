"""UDP datagrams for `sim`: the loopback ports of one run, in one process, on its virtual clock.

What a drone's MAVLink link needs of a socket — bind, `sendto`, a `recvfrom` that never blocks
(`BlockingIOError` when nothing waits, as a non-blocking socket's), `getsockname` — with a
datagram sent becoming an event on the virtual clock at its receiver, made after the send
returns; `on_readable` is called then (a `select` that woke). A socket's deliveries pause,
resume and end with its process (`minicity.clock.Node`). Datagrams to a port nobody has bound
are lost, as on loopback.
"""

from __future__ import annotations

import itertools
from collections import deque
from collections.abc import Callable

from minicity.clock import NodeClock, VirtualClock

Address = tuple[str, int]
EPHEMERAL = 40_000  # the first port handed to a socket bound to port 0


class Datagrams:
    """The bound ports of one run."""

    def __init__(self, clock: VirtualClock) -> None:
        self.clock = clock
        self.bound: dict[Address, InProcessSocket] = {}
        self._ports = itertools.count(EPHEMERAL)

    def socket(self, clock: NodeClock) -> InProcessSocket:
        return InProcessSocket(self, clock)


class InProcessSocket:
    """One node's datagram socket."""

    def __init__(self, net: Datagrams, clock: NodeClock) -> None:
        self._net = net
        self._clock = clock
        self._address: Address | None = None
        self._queue: deque[tuple[bytes, Address]] = deque()
        self.on_readable: Callable[[], None] | None = None
        self.closed = False

    def bind(self, address: Address) -> None:
        host, port = address
        host = "127.0.0.1" if host in ("", "0.0.0.0", "localhost") else host
        if port == 0:
            port = next(self._net._ports)
        if (host, port) in self._net.bound:
            raise OSError(98, f"address already in use: {host}:{port}")
        self._address = (host, port)
        self._net.bound[self._address] = self

    def getsockname(self) -> Address:
        if self._address is None:
            raise OSError(22, "not bound")
        return self._address

    def setblocking(self, flag: bool) -> None:
        """Always non-blocking: no virtual time passes inside a call."""

    def sendto(self, data: bytes, address: Address) -> int:
        if self.closed:
            raise OSError(9, "bad file descriptor")
        if self._address is None:
            self.bind(("127.0.0.1", 0))
        host, port = address
        peer = self._net.bound.get(("127.0.0.1" if host == "localhost" else host, port))
        if peer is not None:
            self._net.clock.call_soon(peer._clock.node, peer._arrive, bytes(data), self._address)
        return len(data)

    def _arrive(self, data: bytes, sender: Address) -> None:
        if self.closed:
            return
        self._queue.append((data, sender))
        if self.on_readable is not None:
            self.on_readable()

    def recvfrom(self, size: int) -> tuple[bytes, Address]:
        if not self._queue:
            raise BlockingIOError(11, "no datagram waiting")
        data, sender = self._queue.popleft()
        return data[:size], sender

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            if self._address is not None and self._net.bound.get(self._address) is self:
                del self._net.bound[self._address]
