"""What both drone processes' shells share: MAVLink datagrams handled as they arrive, the
core stepped once a period. In sim the clock does both (`start`); in hil each shell's own
`select` loop calls the same `on_readable` and `tick`."""

from __future__ import annotations

from drones.mavlink_udp import MavlinkUdp
from minicity.clock import Clock, Timer


class MavlinkShell:
    """A base for a shell with `udp`, `clock`, `period_ns`, `on_readable` and `tick`."""

    udp: MavlinkUdp
    clock: Clock
    period_ns: int
    _timer: Timer | None = None

    def on_readable(self) -> None:
        raise NotImplementedError

    def tick(self) -> None:
        raise NotImplementedError

    def start(self) -> None:
        """On the clock (sim): a tick every period, datagrams as they arrive."""
        self.udp.sock.on_readable = self.on_readable
        self._timer = self.clock.every(self.period_ns, self.tick, first_ns=self.clock.now_ns())

    def stop(self) -> None:
        if self._timer is not None:
            self._timer.cancel()
