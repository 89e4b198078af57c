"""The link: Zenoh sessions with typed publishers and subscribers, queryables, liveliness and
fault injection.

A process opens one `Link` (a context manager). Everything it sends or receives goes through
the key registry (`schemas.keys`) and is encoded and validated by `schemas.codec`. A bad payload
is counted, logged rate-limited and dropped: nothing received can raise into the process. Every
link declares a liveliness token `<prefix>/alive/<kind>/<id>`, follows the fault rule set on
`<prefix>/admin/faults`, and answers `<prefix>/admin/link/<kind>/<id>` with its counters.
"""

from __future__ import annotations

import json
import logging
import os
import threading
import time
from collections.abc import Callable, Iterable
from typing import Any, Generic, TypeVar

import msgspec
import zenoh

from minicity.clock import ClockSample, read_clocks, serve_clock
from minicity.config import LinkConfig
from minicity.errors import LinkError
from minicity.faults import FaultChannel, FaultEngine, check_rule
from minicity.ratelog import RateLimitedLog
from minicity.scheduler import Scheduler
from schemas import codec
from schemas.admin import FaultRuleSet, LinkQuery, LinkReport, SubscriptionStats
from schemas.header import Header
from schemas.keys import ALIVE, CLOCK, FAULT_RULES, LINK_REPORT, Keys, Service, Topic, check_chunk

T = TypeVar("T")
Q = TypeVar("Q")
R = TypeVar("R")

log = logging.getLogger("minicity.link")
_DECODE_ERRORS = (msgspec.DecodeError, msgspec.ValidationError, UnicodeDecodeError)


class RejectedError(ValueError):
    """Raised by a subscription's callback for a message that decoded but is invalid all the
    same (a check the schema cannot express): counted as a bad payload, not a handler error."""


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


class Publisher(Generic[T]):
    """Sends one topic's messages on one key; stamps headers with `header()`.

    Any thread may send (a subscriber's callback often does); `close` may come from another
    while one sends, so the Zenoh publisher is used under a lock — zenoh-python refuses a
    concurrent undeclare ("Already borrowed") — and a closed publisher drops what it is given.
    """

    def __init__(self, link: Link, topic: Topic[T], key: str) -> None:
        self.key = key
        self.topic = topic
        self._link = link
        self._seq = 0
        self._seq_lock = threading.Lock()
        self._lock = threading.Lock()  # guards _pub and _closed
        self._closed = False
        self._pub = link.session.declare_publisher(
            key,
            encoding=zenoh.Encoding.APPLICATION_JSON,
            congestion_control=(
                zenoh.CongestionControl.BLOCK if topic.reliable else zenoh.CongestionControl.DROP
            ),
            express=topic.express,
        )
        self._faults: FaultChannel = link.faults.channel(f"pub:{key}", "send")

    def header(self, stamp_ns: int | None = None) -> Header:
        """The next header of this stream: this node, the next sequence number, now."""
        with self._seq_lock:
            seq = self._seq
            self._seq += 1
        return Header(self._link.node, seq, time.time_ns() if stamp_ns is None else stamp_ns)

    def matched(self) -> bool:
        """True once at least one subscriber anywhere matches this key."""
        with self._lock:
            return not self._closed and bool(self._pub.matching_status.matching)

    def wait_matched(self, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while not self.matched():
            if time.monotonic() > deadline:
                return False
            time.sleep(0.005)
        return True

    def put(self, msg: T) -> None:
        self.put_bytes(codec.encode(msg))

    def put_bytes(self, payload: bytes) -> None:
        for _ in range(self._route(payload, time.time_ns())):
            self._send(payload)

    def _route(self, payload: bytes, now_ns: int) -> int:
        """Through the send-side fault rules: the delayed copies scheduled, the number of
        copies to send at once returned (0 lost, 2 duplicated)."""
        delays = self._faults.decide(self.key, now_ns)
        if delays is None:
            return 1
        for d in delays:
            if d > 0:
                self._link.scheduler.call_later(d, self._send, payload)
        return sum(1 for d in delays if d <= 0)

    def _send(self, payload: bytes) -> None:
        with self._lock:
            if not self._closed:
                self._pub.put(payload)

    def close(self) -> None:
        with self._lock:
            if self._closed:
                return
            self._closed = True
            try:
                self._pub.undeclare()
            except zenoh.ZError:
                pass


def put_burst(burst: Iterable[tuple[Publisher[Any], bytes]]) -> None:
    """Send each payload on its publisher: the fault rules decided for all of them first, then
    the puts back to back. Zenoh's transmit thread wakes when a put finds it asleep, and a
    wake-up across CPUs is slow on this VM; puts a few µs apart wake it for nearly every one.
    60 poses back to back take 0.19–0.23 ms, spread by the Python between them 0.34–0.42 ms
    (a subscriber in another process; docs/mocap.md)."""
    now_ns = time.time_ns()
    due = [(pub, payload, pub._route(payload, now_ns)) for pub, payload in burst]
    for pub, payload, copies in due:
        for _ in range(copies):
            pub._send(payload)


class Subscription(Generic[T]):
    """Receives one topic on a key expression, through the fault layer, decoded and validated.
    The callback runs in Zenoh's network thread (`in_network_thread`): it hands work on, it
    does not wait.

    Counters live in `stats`; `handle()` is the whole receive pipeline (also used by benchmarks).
    """

    def __init__(
        self,
        link: Link,
        topic: Topic[T],
        expr: str,
        callback: Callable[[T], None],
        apply_faults: bool = True,
    ) -> None:
        self.topic = topic
        self.expr = expr
        self.stats = SubscriptionStats(key=expr)
        self._link = link
        self._callback = callback
        self._decoder = codec.decoder(topic.type)
        self._max = link.config.max_payload_bytes
        stream = f"sub:{expr}:{len(link._subscriptions)}"  # stable: seeds repeat run to run
        self._faults = link.faults.channel(stream, "receive") if apply_faults else None
        self._sub = link.session.declare_subscriber(expr, in_network_thread(self._on_sample))

    def _on_sample(self, sample: zenoh.Sample) -> None:
        try:
            self.handle(str(sample.key_expr), sample.payload.to_bytes())
        except Exception:  # never let anything escape into Zenoh's thread
            self._link.ratelog.warning(f"sub-crash:{self.expr}", "receive on %s failed", self.expr)

    def handle(self, key: str, payload: bytes) -> None:
        st = self.stats
        st.received += 1
        if len(payload) > self._max:
            st.oversize += 1
            self._link.ratelog.warning(
                f"oversize:{self.expr}",
                "dropped %d-byte payload on %s (limit %d)",
                len(payload),
                key,
                self._max,
            )
            return
        delays = self._faults.decide(key, time.time_ns()) if self._faults is not None else None
        if delays is None:
            self._deliver(key, payload)
            return
        if not delays:
            st.fault_dropped += 1
            return
        for d in delays:
            if d <= 0:
                self._deliver(key, payload)
            else:
                self._link.scheduler.call_later(d, self._deliver, key, payload)

    def _deliver(self, key: str, payload: bytes) -> None:
        st = self.stats
        try:
            msg = self._decoder.decode(payload)
        except _DECODE_ERRORS as exc:
            st.bad_payload += 1
            self._link.ratelog.warning(
                f"bad:{self.expr}", "dropped bad payload on %s: %s", key, exc
            )
            return
        try:
            self._callback(msg)
        except RejectedError as exc:
            st.bad_payload += 1
            self._link.ratelog.warning(
                f"bad:{self.expr}", "dropped bad payload on %s: %s", key, exc
            )
            return
        except Exception:
            st.handler_errors += 1
            log.exception("handler for %s failed", key)
            return
        st.delivered += 1

    def close(self) -> None:
        try:
            self._sub.undeclare()
        except zenoh.ZError:
            pass


class Closable:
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


class RawSubscription:
    """Bytes as they are on the wire, without decoding or faults, pulled by one consumer thread
    (the recorder). Zenoh queues samples in a bounded FIFO without taking the GIL, and when the
    FIFO is full it holds the sender back instead of dropping: a log loses nothing.
    """

    def __init__(self, link: Link, expr: str, capacity: int = 1 << 17) -> None:
        self.stats = SubscriptionStats(key=expr)
        self._sub = link.session.declare_subscriber(expr, zenoh.handlers.FifoChannel(capacity))

    def poll(self) -> tuple[str, bytes, int] | None:
        """The next (key, payload, receive time in Unix ns), or None if nothing is waiting."""
        sample = self._sub.try_recv()
        if sample is None:
            return None
        self.stats.received += 1
        self.stats.delivered += 1
        return str(sample.key_expr), sample.payload.to_bytes(), time.time_ns()

    def close(self) -> None:
        try:
            self._sub.undeclare()
        except zenoh.ZError:
            pass


class ArrivalLog:
    """Every payload on `expr` with its receipt time, for a benchmark that must stamp an
    arrival before any work on it. The callback only stamps and keeps the payload's bytes (not
    the sample: keeping the samples, a 12 s `bench mocap` grew to 240 MB, against 130 MB with
    the bytes); nothing is decoded or counted until the log is taken. One that took the key
    and counted each sample as it came took 10 µs or so a sample, and a frame's 60th pose
    reached it 0.6 ms after the first: the benchmark's own cost, not the link's
    (docs/mocap.md). It runs in zenoh-python's callback thread, not the network thread: there,
    each of a frame's 60 poses waited for the GIL and held up the ones behind it (`bench mocap`
    p99 3.37 against 2.88 ms, 4 runs each)."""

    def __init__(self, link: Link, expr: str) -> None:
        self.stats = SubscriptionStats(key=expr)
        self._log: list[tuple[int, bytes]] = []
        keep, now = self._log.append, time.time_ns

        def on_sample(sample: zenoh.Sample) -> None:
            keep((now(), sample.payload.to_bytes()))

        self._sub = link.session.declare_subscriber(expr, on_sample)

    def take(self) -> list[tuple[int, bytes]]:
        """(receipt time in Unix ns, payload) of every sample since the last take."""
        n = len(self._log)
        log = self._log[:n]
        del self._log[:n]  # what the callback thread appended meanwhile stays for the next
        self.stats.received += n
        self.stats.delivered += n
        return log

    def close(self) -> None:
        try:
            self._sub.undeclare()
        except zenoh.ZError:
            pass


class Link:
    """One process's connection to the city: a Zenoh session plus minicity's contracts.

    `kind` and `id` name the process (node `kind/id`, e.g. `agent/7`) in liveliness tokens,
    headers and fault rules.
    """

    def __init__(
        self,
        config: LinkConfig,
        kind: str,
        id: str,
        *,
        follow_faults: bool = True,
    ) -> None:
        self.config = config
        self.keys = Keys(config.prefix)
        self.kind = check_chunk(kind, "kind")
        self.id = check_chunk(id, "id")
        self.node = f"{kind}/{id}"
        self.ratelog = RateLimitedLog(log)
        self.scheduler = Scheduler()
        for rule in config.faults:
            check_rule(rule)
        self.faults = FaultEngine(self.node, config.faults)
        self.closed = False
        self._closeables: list[Publisher[Any] | Subscription[Any] | RawSubscription | Closable] = []
        self._subscriptions: list[Subscription[Any] | RawSubscription | ArrivalLog] = []
        try:
            self.session = zenoh.open(zenoh_config(config))
        except zenoh.ZError as exc:
            raise LinkError(f"cannot open Zenoh session ({config.mode}): {exc}") from None
        self._token: Closable | None = None
        self._closeables.append(Closable(serve_clock(  # every process: its host's clock
            self.session, self.keys.key(CLOCK, kind=kind, id=id), self.node)))
        if follow_faults:
            self.subscribe(FAULT_RULES, self._on_rules, apply_faults=False)
            self.serve(LINK_REPORT, self._report, kind=kind, id=id)
            # Discovery of the others takes a few ms after open: ask for their rule set in the
            # background rather than delay every process's start.
            fetcher = threading.Thread(target=self._fetch_rules, name="fault-rules", daemon=True)
            fetcher.start()

    def ready(self) -> None:
        """Declare this process's liveliness token: call once its subscriptions are in place,
        so whoever waits for it can rely on being heard. Safe to call twice."""
        if self._token is None:
            self._token = Closable(
                self.session.liveliness().declare_token(
                    self.keys.key(ALIVE, kind=self.kind, id=self.id)
                )
            )
            self._closeables.append(self._token)

    # --- context manager -------------------------------------------------------------
    def __enter__(self) -> Link:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Undeclare everything and close the session; safe to call twice."""
        if self.closed:
            return
        self.closed = True
        self.scheduler.close()
        for c in reversed(self._closeables):
            c.close()
        try:
            self.session.close()
        except zenoh.ZError:
            pass

    # --- pub/sub ---------------------------------------------------------------------
    def publisher(self, topic: Topic[T], **params: str) -> Publisher[T]:
        pub = Publisher(self, topic, self.keys.key(topic, **params))
        self._closeables.append(pub)
        return pub

    def subscribe(
        self,
        topic: Topic[T],
        callback: Callable[[T], None],
        *,
        apply_faults: bool = True,
        **params: str,
    ) -> Subscription[T]:
        """Subscribe to `topic`; parameters left out match every value. `callback` runs in
        Zenoh's network thread: short, and never waiting on Zenoh."""
        sub = Subscription(self, topic, self.keys.expr(topic, **params), callback, apply_faults)
        self._subscriptions.append(sub)
        self._closeables.append(sub)
        return sub

    def subscribe_raw(self, expr: str) -> RawSubscription:
        sub = RawSubscription(self, expr)
        self._subscriptions.append(sub)
        self._closeables.append(sub)
        return sub

    def log_arrivals(self, expr: str) -> ArrivalLog:
        """Samples on `expr` stamped on arrival, for benchmarks (see `ArrivalLog`)."""
        log = ArrivalLog(self, expr)
        self._subscriptions.append(log)
        self._closeables.append(log)
        return log

    def put_raw(self, key: str, payload: bytes) -> None:
        """Send bytes on a key (replay): no stamping, no faults."""
        self.session.put(key, payload, encoding=zenoh.Encoding.APPLICATION_JSON)

    # --- request/reply ---------------------------------------------------------------
    def serve(self, service: Service[Q, R], handler: Callable[[Q], R], **params: str) -> Closable:
        """Answer requests on `service`; a bad request gets an error reply, never a crash."""
        key = self.keys.key(service, **params)
        decoder = codec.decoder(service.request)

        def on_query(query: zenoh.Query) -> None:
            # Ended explicitly (drop on exit): a log record that keeps the exception keeps its
            # traceback, this frame and the query, and the asker would wait out its timeout.
            with query:
                answer(query)

        def answer(query: zenoh.Query) -> None:
            try:
                payload = query.payload.to_bytes() if query.payload is not None else b"{}"
                request = decoder.decode(payload)
            except _DECODE_ERRORS as exc:
                self.ratelog.warning(f"badq:{key}", "bad request on %s: %s", key, exc)
                query.reply_err(f"bad request: {exc}")
                return
            try:
                reply = handler(request)
            except Exception as exc:
                log.exception("service %s failed", key)
                query.reply_err(f"{type(exc).__name__}: {exc}")
                return
            query.reply(key, codec.encode(reply), encoding=zenoh.Encoding.APPLICATION_JSON)

        q = Closable(self.session.declare_queryable(key, on_query))
        self._closeables.append(q)
        return q

    def request(
        self, service: Service[Q, R], request: Q, *, timeout_s: float = 1.0, **params: str
    ) -> list[R]:
        """Ask every server matching `params` (left out: all); returns the decoded replies.

        Error replies and undecodable replies are logged and left out.
        """
        expr = self.keys.expr(service, **params)
        replies = self.session.get(
            expr,
            payload=codec.encode(request),
            timeout=timeout_s,
            target=zenoh.QueryTarget.ALL,
            consolidation=zenoh.ConsolidationMode.NONE,
        )
        decoder = codec.decoder(service.reply)
        out: list[R] = []
        for reply in replies:
            if reply.ok is None:
                log.warning("error reply on %s: %s", expr, _text(reply.err.payload.to_bytes()))
                continue
            try:
                out.append(decoder.decode(reply.ok.payload.to_bytes()))
            except _DECODE_ERRORS as exc:
                self.ratelog.warning(f"badr:{expr}", "bad reply on %s: %s", expr, exc)
        return out

    def request_one(
        self, service: Service[Q, R], request: Q, *, timeout_s: float = 1.0, **params: str
    ) -> R:
        """Ask one concrete server; LinkError if it does not answer in time."""
        replies = self.request(service, request, timeout_s=timeout_s, **params)
        if not replies:
            raise LinkError(f"no reply from {self.keys.expr(service, **params)} in {timeout_s} s")
        return replies[0]

    def clocks(self, timeout_s: float = 0.25) -> list[ClockSample]:
        """How far ahead of this process's clock every other process's host is."""
        return read_clocks(self.session, self.keys.expr(CLOCK), timeout_s)

    # --- liveliness ------------------------------------------------------------------
    def alive(self, kind: str | None = None, timeout_s: float = 1.0) -> set[tuple[str, str]]:
        """The (kind, id) of every process whose token is present now."""
        params = {"kind": kind} if kind else {}
        out: set[tuple[str, str]] = set()
        for reply in self.session.liveliness().get(
            self.keys.expr(ALIVE, **params), timeout=timeout_s
        ):
            if reply.ok is not None:
                found = self.keys.match(str(reply.ok.key_expr))
                if found:
                    out.add((found[1]["kind"], found[1]["id"]))
        return out

    def watch_alive(
        self, callback: Callable[[str, str, bool], None], kind: str | None = None
    ) -> Closable:
        """Call `callback(kind, id, alive)` for every process present now and every change."""
        params = {"kind": kind} if kind else {}

        def on_change(sample: zenoh.Sample) -> None:
            found = self.keys.match(str(sample.key_expr))
            if found:
                try:
                    callback(found[1]["kind"], found[1]["id"], sample.kind == zenoh.SampleKind.PUT)
                except Exception:
                    log.exception("liveliness handler failed")

        sub = Closable(
            self.session.liveliness().declare_subscriber(
                self.keys.expr(ALIVE, **params), on_change, history=True
            )
        )
        self._closeables.append(sub)
        return sub

    # --- fault rules -----------------------------------------------------------------
    def _on_rules(self, ruleset: FaultRuleSet) -> None:
        for rule in ruleset.rules:
            try:
                check_rule(rule)
            except ValueError as exc:
                raise RejectedError(f"fault rule set v{ruleset.version}: {exc}") from None
        if self.faults.update(ruleset):
            log.info(
                "%s: fault rules v%d (%d rules)", self.node, ruleset.version, len(ruleset.rules)
            )

    def _fetch_rules(self) -> None:
        """A late joiner takes the newest rule set any running process holds."""
        try:
            reports = self.request(LINK_REPORT, LinkQuery(), timeout_s=0.5)
        except zenoh.ZError:
            return  # the link closed before the answers came: there is nothing to follow
        newest = max(
            (r.rules for r in reports if r.rules is not None and r.node != self.node),
            key=lambda rs: rs.version,
            default=None,
        )
        if newest is not None:
            try:
                self._on_rules(newest)
            except RejectedError as exc:
                self.ratelog.warning("badrules", "ignored %s", exc)

    def _report(self, _query: LinkQuery) -> LinkReport:
        return LinkReport(
            header=Header(self.node, 0, time.time_ns()),
            node=self.node,
            pid=os.getpid(),
            rules_version=self.faults.version,
            rules_installed_ns=self.faults.installed_ns,
            rules=self.faults.ruleset,
            counters=list(self.faults.counters.values()),
            subscriptions=[s.stats for s in self._subscriptions],
        )


def _text(payload: bytes) -> str:
    return payload.decode("utf-8", "replace")
