"""What moves a link's bytes: the small interface under `minicity.link.Link`.

The link keeps everything the backends share — keys, encoding, validation, size limits, fault
rules and counters, liveliness, queryables, admin answers — and a transport only moves bytes
(python-can's `BusABC` over `_recv_internal` is the model). Two backends: Zenoh
(`minicity.zenoh_transport`, every process its own session) and in-process
(`minicity.inprocess`, every node of a run in one process on a virtual clock).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass

from minicity.clock_offsets import ClockSample

OnSample = Callable[[str, bytes], None]  # (key, payload)
OnQuery = Callable[[bytes | None], bytes]  # request payload → reply; QueryError: an error reply
OnAlive = Callable[[str, bool], None]  # (token key, present)


class QueryError(Exception):
    """Raised by a query handler: the asker gets an error reply with this text."""


@dataclass(frozen=True, slots=True)
class Reply:
    """One answer to a query: `ok` (the payload) or `err` (the error text)."""

    ok: bytes | None
    err: str | None = None


class Declared(ABC):
    """Something declared on the transport; `close` undeclares it, twice without error."""

    def downsample(self, rates: dict[str, float]) -> None:  # noqa: B027 — optional
        """Receive each key (expression) at most `rates[key]` Hz, the rest dropped on arrival
        (Zenoh: its downsampling interceptor, from the session's config already)."""

    @abstractmethod
    def close(self) -> None: ...


class Sender(Declared):
    """One key's publisher."""

    @abstractmethod
    def put(self, payload: bytes) -> None: ...

    @abstractmethod
    def matched(self) -> bool:
        """True while at least one subscriber anywhere matches the key."""


class Fifo(Declared):
    """Samples queued for one consumer that pulls them (the recorder)."""

    @abstractmethod
    def try_recv(self) -> tuple[str, bytes] | None: ...


class Transport(ABC):
    """One node's way onto the network. Callbacks may run in another thread (Zenoh's) or from
    the event queue (in-process); either way they must be short and never wait on the
    transport."""

    threaded: bool = True  # callbacks come from other threads, and `get` waits for replies

    @abstractmethod
    def sender(self, key: str, *, reliable: bool, express: bool) -> Sender: ...

    @abstractmethod
    def subscribe(self, expr: str, callback: OnSample, *, inline: bool = True) -> Declared:
        """`inline`: call back in the thread that received the sample, where the backend has
        a choice (Zenoh: its network thread, one hand-off less, but it holds up the link)."""

    def observe(self, expr: str, callback: OnSample) -> Declared:
        """Every sample on `expr`, for a consumer that never answers (a recorder): a backend
        may call it back as the sample is put, not as a delivery of its own."""
        return self.subscribe(expr, callback)

    @abstractmethod
    def fifo(self, expr: str, capacity: int) -> Fifo: ...

    @abstractmethod
    def put(self, key: str, payload: bytes) -> None:
        """Bytes on a key as they are (replay)."""

    @abstractmethod
    def queryable(self, key: str, handler: OnQuery) -> Declared: ...

    @abstractmethod
    def get(self, expr: str, payload: bytes, timeout_s: float) -> list[Reply]:
        """Ask every queryable matching `expr`; every reply within `timeout_s`."""

    @abstractmethod
    def token(self, key: str) -> Declared:
        """A liveliness token, present while declared and the node lives."""

    @abstractmethod
    def tokens(self, expr: str, timeout_s: float) -> list[str]:
        """The keys of the tokens present now."""

    @abstractmethod
    def watch_tokens(self, expr: str, callback: OnAlive) -> Declared:
        """`callback` for every token present now, then for each that comes or goes."""

    @abstractmethod
    def serve_clock(self, key: str, node: str) -> Declared:
        """Answer clock readings on `key` (minicity.clock_offsets)."""

    @abstractmethod
    def read_clocks(self, expr: str, timeout_s: float) -> list[ClockSample]: ...

    def downsample(self, rates: dict[str, float]) -> None:  # noqa: B027 — optional
        """Receive each key (expression) at most `rates[key]` Hz, the rest dropped on arrival
        (Zenoh: its downsampling interceptor, from the session's config already)."""

    @abstractmethod
    def close(self) -> None: ...
