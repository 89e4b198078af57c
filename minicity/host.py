"""Where one process's shells run, and what they are handed there.

A shell does not open its own Zenoh session, CAN bus or clock: its command's `start(args,
host, stack)` asks its `Host`. In `hil` (`Host()`) that is a Zenoh session per link with the
wall clock, and the car's CAN bus as configured; in `sim` (`Host.sim`) it is the run's
in-process network, the node's share of the virtual clock, and the run's in-process CAN
channels — so one `start` serves both modes, and a process fault on the node reaches every
call and delivery of the process.
"""

from __future__ import annotations

from collections.abc import Callable
from contextlib import ExitStack
from typing import Any

import can

from minicity.clock import NodeClock
from minicity.config import LinkConfig
from minicity.inprocess import InProcessTransport, Network
from minicity.inprocess_can import CanChannels, InProcessCanBus
from minicity.inprocess_udp import Datagrams, InProcessSocket
from minicity.link import Link


class Host:
    """hil by default; `Host.sim(...)` for one node of a simulated run."""

    def __init__(self) -> None:
        self.network: Network | None = None
        self.can: CanChannels | None = None
        self.datagrams: Datagrams | None = None
        self._transport: InProcessTransport | None = None

    @classmethod
    def sim(cls, network: Network, can_channels: CanChannels, name: str,
            datagrams: Datagrams | None = None) -> Host:
        """Node `name` (a process of the run) on `network`."""
        host = cls()
        host.network = network
        host.can = can_channels
        host.datagrams = datagrams
        host._transport = network.open(name)
        return host

    @property
    def simulated(self) -> bool:
        return self.network is not None

    @property
    def clock(self) -> NodeClock | None:
        """The node's clock in sim; None in hil (each link keeps its own wall clock)."""
        return self._transport.clock if self._transport is not None else None

    def link(self, config: LinkConfig, kind: str, id: str, **kwargs: Any) -> Link:
        """A link for the process (in sim the node's one transport: one link per process)."""
        if self._transport is None:
            return Link(config, kind, id, **kwargs)
        return Link(config, kind, id, transport=self._transport, clock=self._transport.clock,
                    **kwargs)

    def can_bus(self, channel: str, open_real: Callable[[], can.BusABC]) -> can.BusABC:
        """The car's bus: `open_real()` in hil; in sim a member of the run's `channel`."""
        if self.can is None or self.clock is None:
            return open_real()
        return InProcessCanBus(channel, channels=self.can, clock=self.clock)

    def datagram_socket(self) -> InProcessSocket | None:
        """In sim an unbound socket on the run's loopback; None in hil (open a real one)."""
        if self.datagrams is None or self.clock is None:
            return None
        return self.datagrams.socket(self.clock)

    def listen(self, bus: can.BusABC, on_frame: Callable[[can.Message], None],
               stack: ExitStack) -> None:
        """`on_frame` for every frame the bus receives: python-can's notifier thread in hil,
        the virtual clock's deliveries in sim."""
        if isinstance(bus, InProcessCanBus):
            bus.add_listener(on_frame)
            return
        notifier = can.Notifier(bus, [on_frame], timeout=0.1)
        stack.callback(notifier.stop)
