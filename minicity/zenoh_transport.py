"""The Zenoh transport: one Zenoh session per process (`hil`, and every real deployment)."""

from __future__ import annotations

import json
import threading
from collections.abc import Callable
from typing import Any

import zenoh

from minicity.clock_offsets import ClockSample, read_clocks, serve_clock
from minicity.config import LinkConfig
from minicity.errors import LinkError
from minicity.transport import (
    Declared,
    Fifo,
    OnAlive,
    OnQuery,
    OnSample,
    QueryError,
    Reply,
    Sender,
    Transport,
)

JSON = zenoh.Encoding.APPLICATION_JSON


def zenoh_config(cfg: LinkConfig) -> zenoh.Config:
    """A Zenoh config from a LinkConfig: never multicast scouting (traffic stays where the
    endpoints say), gossip between peers so a mesh forms from one meeting point."""
    zc = zenoh.Config()
    settings: dict[str, Any] = {
        "mode": cfg.mode,
        "connect/endpoints": cfg.connect,
        "listen/endpoints": cfg.listen,
        "scouting/multicast/enabled": False,
        "scouting/gossip/enabled": cfg.gossip,
        "transport/link/tx/lease": cfg.lease_ms,
        # Zenoh holds a batch up to 1 ms for more messages when its transmit thread is busy;
        # at every hop. A frame's 60 poses through the router: p99 3.2–3.5 ms with the hold,
        # 1.9–2.1 ms without (60-pose bursts to a client of the router, nothing else running).
        "transport/link/tx/queue/batching/time_limit": 0,
        # Without the hold a batch carries a message or two, and the data queue holds 2
        # batches: a receiver off its CPU for a moment (a recorder among 25 processes on two
        # cores) had real-time messages dropped on its link. Batches are allocated lazily: a
        # longer queue costs memory only while it is used.
        "transport/link/tx/queue/size/data": 16,
        # Zenoh puts a message over 3 KB (a process's link report, a scene) in shared memory,
        # from a 16 MiB pool each process allocates the first time, and maps the sender's pool
        # into every receiver: a one-time 16–20 MB step in a soak's mainframe, router and every
        # process restarted on a busy link. Our messages are small; loopback TCP carries them.
        "transport/shared_memory/enabled": False,
    }
    settings.update(cfg.zenoh)
    for path, value in settings.items():
        zc.insert_json5(path, json.dumps(value))
    return zc


def in_network_thread(fn: Callable[[zenoh.Sample], None]) -> zenoh.handlers.Callback:
    """`fn` called in the Zenoh thread that received the sample. zenoh-python's default runs a
    Python callback in a thread of its own, fed through a channel: one more wake-up and GIL
    hand-off per message (`bench e2e --cars 1` p50 0.97 → 0.88 ms, docs/performance.md). So a
    callback must be short and must never wait on Zenoh (no request): it holds up its link."""
    return zenoh.handlers.Callback(fn, indirect=False)


class _Declared(Declared):
    """A Zenoh declaration that can be undeclared twice without error."""

    def __init__(self, declared: Any) -> None:
        self._declared: Any = declared

    def close(self) -> None:
        if self._declared is not None:
            try:
                self._declared.undeclare()
            except zenoh.ZError:
                pass
            self._declared = None


class _Sender(Sender):
    """`close` may come from another thread while one sends, so the Zenoh publisher is used
    under a lock — zenoh-python refuses a concurrent undeclare ("Already borrowed") — and a
    closed sender drops what it is given."""

    def __init__(self, session: zenoh.Session, key: str, reliable: bool, express: bool) -> None:
        self._lock = threading.Lock()
        self._closed = False
        self._pub = session.declare_publisher(
            key, encoding=JSON, express=express,
            congestion_control=(zenoh.CongestionControl.BLOCK if reliable
                                else zenoh.CongestionControl.DROP))

    def put(self, payload: bytes) -> None:
        with self._lock:
            if not self._closed:
                self._pub.put(payload)

    def matched(self) -> bool:
        with self._lock:
            return not self._closed and bool(self._pub.matching_status.matching)

    def close(self) -> None:
        with self._lock:
            if self._closed:
                return
            self._closed = True
            try:
                self._pub.undeclare()
            except zenoh.ZError:
                pass


class _Fifo(Fifo):
    """Zenoh queues samples in a bounded FIFO without taking the GIL, and when the FIFO is full
    it holds the sender back instead of dropping: a log loses nothing."""

    def __init__(self, session: zenoh.Session, expr: str, capacity: int) -> None:
        self._sub = session.declare_subscriber(expr, zenoh.handlers.FifoChannel(capacity))

    def try_recv(self) -> tuple[str, bytes] | None:
        sample = self._sub.try_recv()
        if sample is None:
            return None
        return str(sample.key_expr), sample.payload.to_bytes()

    def close(self) -> None:
        try:
            self._sub.undeclare()
        except zenoh.ZError:
            pass


class ZenohTransport(Transport):
    def __init__(self, config: LinkConfig) -> None:
        try:
            self.session = zenoh.open(zenoh_config(config))
        except zenoh.ZError as exc:
            raise LinkError(f"cannot open Zenoh session ({config.mode}): {exc}") from None

    def sender(self, key: str, *, reliable: bool, express: bool) -> Sender:
        return _Sender(self.session, key, reliable, express)

    def subscribe(self, expr: str, callback: OnSample, *, inline: bool = True) -> Declared:
        def on_sample(sample: zenoh.Sample) -> None:
            callback(str(sample.key_expr), sample.payload.to_bytes())

        handler = in_network_thread(on_sample) if inline else on_sample
        return _Declared(self.session.declare_subscriber(expr, handler))

    def fifo(self, expr: str, capacity: int) -> Fifo:
        return _Fifo(self.session, expr, capacity)

    def put(self, key: str, payload: bytes) -> None:
        self.session.put(key, payload, encoding=JSON)

    def queryable(self, key: str, handler: OnQuery) -> Declared:
        def on_query(query: zenoh.Query) -> None:
            # Ended explicitly (drop on exit): a log record that keeps the exception keeps its
            # traceback, this frame and the query, and the asker would wait out its timeout.
            with query:
                try:
                    reply = handler(query.payload.to_bytes() if query.payload is not None
                                    else None)
                except QueryError as exc:
                    query.reply_err(str(exc))
                    return
                query.reply(key, reply, encoding=JSON)

        return _Declared(self.session.declare_queryable(key, on_query))

    def get(self, expr: str, payload: bytes, timeout_s: float) -> list[Reply]:
        out = []
        for reply in self.session.get(expr, payload=payload, timeout=timeout_s,
                                      target=zenoh.QueryTarget.ALL,
                                      consolidation=zenoh.ConsolidationMode.NONE):
            if reply.ok is None:
                out.append(Reply(None, reply.err.payload.to_bytes().decode("utf-8", "replace")))
            else:
                out.append(Reply(reply.ok.payload.to_bytes()))
        return out

    def token(self, key: str) -> Declared:
        return _Declared(self.session.liveliness().declare_token(key))

    def tokens(self, expr: str, timeout_s: float) -> list[str]:
        return [str(r.ok.key_expr) for r in self.session.liveliness().get(expr, timeout=timeout_s)
                if r.ok is not None]

    def watch_tokens(self, expr: str, callback: OnAlive) -> Declared:
        def on_change(sample: zenoh.Sample) -> None:
            callback(str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT)

        return _Declared(self.session.liveliness().declare_subscriber(expr, on_change,
                                                                       history=True))

    def serve_clock(self, key: str, node: str) -> Declared:
        return _Declared(serve_clock(self.session, key, node))

    def read_clocks(self, expr: str, timeout_s: float) -> list[ClockSample]:
        return read_clocks(self.session, expr, timeout_s)

    def close(self) -> None:
        try:
            self.session.close()
        except zenoh.ZError:
            pass
