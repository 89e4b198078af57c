"""A python-can bus for `sim`: every member in one process, frames delivered on the virtual
clock.

python-can's `virtual` interface is the model — the members of one channel in one process hear
each other's frames — but its frames go through thread queues and must be polled, and carry
wall-clock stamps. Here a frame sent becomes an event on the run's virtual clock for every
other member of its channel, made after the send returns, stamped with virtual time: a shell
on the bus is event-driven in `sim` as a `can.Notifier` makes it in `hil`. A member with
listeners (`add_listener`) is called with each frame; one without keeps them for `recv`,
which never blocks (no virtual time passes inside a call). A member's deliveries pause,
resume and end with its process (`minicity.clock.Node`).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from typing import Any

import can

from minicity.clock import NS, Clock, VirtualClock

Listener = Callable[[can.Message], None]


class CanChannels:
    """The buses of one run, by channel (one per car, as on the lab's cars)."""

    def __init__(self, clock: VirtualClock) -> None:
        self.clock = clock
        self.members: dict[str, list[InProcessCanBus]] = {}


class InProcessCanBus(can.BusABC):
    """One member of an in-process channel; `clock` is its process's (a `NodeClock`)."""

    def __init__(self, channel: str, *, channels: CanChannels, clock: Clock,
                 receive_own_messages: bool = False, **kwargs: Any) -> None:
        super().__init__(channel=channel, **kwargs)
        self.channel_info = f"in-process CAN bus {channel}"
        self._name = str(channel)
        self._channels = channels
        self._clock = clock
        self._own = receive_own_messages
        self._queue: deque[can.Message] = deque()
        self._listeners: list[Listener] = []
        self._open = True
        channels.members.setdefault(self._name, []).append(self)

    def add_listener(self, listener: Listener) -> None:
        """Call `listener` with every frame that arrives from now on (instead of `recv`)."""
        self._listeners.append(listener)

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if not self._open:
            raise can.CanOperationError("bus is closed")
        stamp = self._clock.now_ns() / NS
        clock = self._channels.clock
        for member in self._channels.members.get(self._name, ()):
            if member is not self or self._own:
                clock.call_soon(member._clock.node, member._arrive, _copy(msg, stamp,
                                                                          self._name))

    def _arrive(self, msg: can.Message) -> None:
        if not self._open:
            return
        if self._listeners:
            for listener in self._listeners:
                listener(msg)
        else:
            self._queue.append(msg)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        return (self._queue.popleft() if self._queue else None), False

    def shutdown(self) -> None:
        if self._open:
            self._open = False
            members = self._channels.members.get(self._name, [])
            if self in members:
                members.remove(self)
        super().shutdown()


def _copy(msg: can.Message, stamp: float, channel: str) -> can.Message:
    """The frame as a receiver sees it: its own copy, stamped, received."""
    return can.Message(
        timestamp=stamp, arbitration_id=msg.arbitration_id, is_extended_id=msg.is_extended_id,
        is_remote_frame=msg.is_remote_frame, is_error_frame=msg.is_error_frame, channel=channel,
        dlc=msg.dlc, data=bytes(msg.data), is_fd=msg.is_fd, is_rx=True,
        bitrate_switch=msg.bitrate_switch, error_state_indicator=msg.error_state_indicator,
    )
