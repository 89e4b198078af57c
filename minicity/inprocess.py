"""The in-process transport: every node of a run in one OS process, on one virtual clock.

A `Network` is the wire between the nodes of one run; each node opens its `InProcessTransport`
on it with its own `NodeClock`. A put becomes one delivery per matching subscriber, an event
on the virtual clock at the same time, made after the call that put it returns (in the order
of the puts: deterministic). Queries are answered at once, in the asker's call. Liveliness
tokens appear and vanish as events. A node's deliveries and calls pause and resume with it
(SIGSTOP/SIGCONT; its tokens vanish after the lease, as a hung Zenoh peer's do) and end with it
(`kill -9`: its declarations vanish at once).

Key expressions match as Zenoh matches them (`zenoh.KeyExpr.intersects`, a pure function: no
session is opened); matches are cached per key until the subscriptions change.
"""

from __future__ import annotations

from collections import deque
from typing import Any

import zenoh

from minicity.clock import NS, Node, NodeClock, VirtualClock
from minicity.clock_offsets import ClockSample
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

LEASE_NS = 1 * NS  # a paused node's tokens vanish after this, as with Zenoh's default lease


class _Entry(Declared):
    """One declaration on the network: a subscription, observer, queryable, token, watcher
    or clock."""

    __slots__ = ("net", "kind", "expr", "fn", "node", "open", "present")

    def __init__(self, net: Network, kind: str, expr: str, fn: Any, node: Node) -> None:
        self.net = net
        self.kind = kind
        self.expr = expr
        self.fn = fn
        self.node = node
        self.open = True
        self.present = True  # a token: false while its node's lease has run out

    def close(self) -> None:
        if self.open:
            self.open = False
            self.net._remove(self)


class _Downsampler:
    """A node's ingress downsampling, as Zenoh's interceptor does it: per rule, a sample is
    kept if a period has passed since the last one kept, otherwise dropped."""

    def __init__(self, rates: dict[str, float]) -> None:
        self._rules = [(zenoh.KeyExpr(k), round(NS / hz)) for k, hz in rates.items()]
        self._last = [-(1 << 62)] * len(self._rules)
        self._rule_of: dict[str, int | None] = {}

    def admit(self, key: str, now_ns: int) -> bool:
        i = self._rule_of.get(key, -1)
        if i == -1:
            ke = zenoh.KeyExpr(key)
            i = self._rule_of[key] = next(
                (j for j, (expr, _) in enumerate(self._rules) if expr.intersects(ke)), None)
        if i is None:
            return True
        if now_ns - self._last[i] >= self._rules[i][1]:
            self._last[i] = now_ns
            return True
        return False


class Network:
    """The wire between the nodes of one run, on one virtual clock."""

    def __init__(self, clock: VirtualClock) -> None:
        self.clock = clock
        self._entries: dict[str, list[_Entry]] = {k: [] for k in
                                                  ("sub", "tap", "query", "token", "watch",
                                                   "clock")}
        self._matches: dict[tuple[str, str], list[_Entry]] = {}
        self._nodes: dict[str, Node] = {}
        self._pauses: dict[str, int] = {}  # how often each node was paused
        self._ingress: dict[Node, _Downsampler] = {}

    # --- nodes -----------------------------------------------------------------------
    def open(self, name: str) -> InProcessTransport:
        """A transport for node `name` (a process), with its own clock."""
        old = self._nodes.get(name)
        if old is not None and not old.dead:
            raise ValueError(f"node {name!r} is already on the network")
        clock = self.clock.node_clock(name)
        self._nodes[name] = clock.node
        return InProcessTransport(self, clock)

    def kill(self, name: str) -> None:
        """`kill -9`: the node's calls stop and its declarations vanish at once."""
        node = self._nodes[name]
        node.kill()
        for entries in self._entries.values():
            for e in [e for e in entries if e.node is node]:
                e.close()

    def pause(self, name: str) -> None:
        """SIGSTOP: the node's calls and deliveries wait; its tokens go after the lease."""
        node = self._nodes[name]
        node.pause()
        self._pauses[name] = pause = self._pauses.get(name, 0) + 1
        self.clock.call_at(self.clock.now_ns() + LEASE_NS, self._lease_expired, node, pause)

    def resume(self, name: str) -> None:
        """SIGCONT: what waited runs now; tokens that went come back."""
        node = self._nodes[name]
        if node.paused:
            node.resume()
            for e in self._entries["token"]:
                if e.node is node and not e.present:
                    e.present = True
                    self._token_changed(e.expr, True)

    def _lease_expired(self, node: Node, pause: int) -> None:
        if not node.paused or self._pauses[node.name] != pause:  # resumed since (or again)
            return
        for e in self._entries["token"]:
            if e.node is node and e.present:
                e.present = False
                self._token_changed(e.expr, False)

    # --- declarations ----------------------------------------------------------------
    def _add(self, entry: _Entry) -> _Entry:
        self._entries[entry.kind].append(entry)
        if entry.kind in ("sub", "tap"):
            self._matches.clear()
        return entry

    def _remove(self, entry: _Entry) -> None:
        self._entries[entry.kind].remove(entry)
        if entry.kind in ("sub", "tap"):
            self._matches.clear()
        elif entry.kind == "token" and entry.present:
            self._token_changed(entry.expr, False)

    def _matching(self, kind: str, key: str) -> list[_Entry]:
        cached = kind in ("sub", "tap")
        found = self._matches.get((kind, key)) if cached else None
        if found is None:
            ke = zenoh.KeyExpr(key)
            found = [e for e in self._entries[kind] if zenoh.KeyExpr(e.expr).intersects(ke)]
            if cached:
                self._matches[(kind, key)] = found
        return found

    # --- moving bytes ----------------------------------------------------------------
    def put(self, key: str, payload: bytes) -> None:
        clock = self.clock
        ingress = self._ingress
        kept: dict[Node, bool] = {}  # one decision per node, however many subscriptions
        for e in self._matching("sub", key):
            limit = ingress.get(e.node)
            if limit is not None:
                keep = kept.get(e.node)
                if keep is None:
                    keep = kept[e.node] = limit.admit(key, clock._now)
                if not keep:
                    continue
            clock.call_soon(e.node, self._deliver, e, key, payload)
        for e in self._matching("tap", key):  # observers: now, unless their node waits
            if e.node.paused:
                clock.call_soon(e.node, self._deliver, e, key, payload)
            elif e.open and not e.node.dead:
                e.fn(key, payload)

    def _deliver(self, entry: _Entry, key: str, payload: bytes) -> None:
        if entry.open:
            entry.fn(key, payload)

    def get(self, expr: str, payload: bytes) -> list[Reply]:
        out = []
        for e in list(self._matching("query", expr)):
            if e.node.paused:
                continue  # it would not answer in time
            try:
                out.append(Reply(e.fn(payload)))
            except QueryError as exc:
                out.append(Reply(None, str(exc)))
        return out

    def _token_changed(self, key: str, present: bool) -> None:
        ke = zenoh.KeyExpr(key)
        for w in self._entries["watch"]:
            if zenoh.KeyExpr(w.expr).intersects(ke):
                self.clock.call_soon(w.node, self._tell, w, key, present)

    def _tell(self, watcher: _Entry, key: str, present: bool) -> None:
        if watcher.open:
            watcher.fn(key, present)

    def tokens(self, expr: str) -> list[str]:
        return sorted({e.expr for e in self._matching("token", expr) if e.present})


class _Sender(Sender):
    def __init__(self, net: Network, key: str) -> None:
        self._net = net
        self._key = key
        self._open = True

    def put(self, payload: bytes) -> None:
        if self._open:
            self._net.put(self._key, payload)

    def matched(self) -> bool:
        net = self._net
        return self._open and bool(net._matching("sub", self._key)
                                   or net._matching("tap", self._key))

    def close(self) -> None:
        self._open = False


class _Fifo(Fifo):
    def __init__(self, entry: _Entry, queue: deque[tuple[str, bytes]]) -> None:
        self._entry = entry
        self._queue = queue

    def try_recv(self) -> tuple[str, bytes] | None:
        return self._queue.popleft() if self._queue else None

    def close(self) -> None:
        self._entry.close()


class InProcessTransport(Transport):
    """One node's transport on a `Network`; `clock` is the node's own."""

    threaded = False

    def __init__(self, net: Network, clock: NodeClock) -> None:
        self.net = net
        self.clock = clock
        self._node = clock.node
        self._mine: list[Declared] = []

    def _keep(self, d: Declared) -> Declared:
        self._mine.append(d)
        return d

    def _entry(self, kind: str, expr: str, fn: Any) -> _Entry:
        if self._node.dead:
            raise RuntimeError(f"node {self._node.name} is dead")
        entry = self.net._add(_Entry(self.net, kind, expr, fn, self._node))
        self._mine.append(entry)
        return entry

    def sender(self, key: str, *, reliable: bool, express: bool) -> Sender:
        return self._keep(_Sender(self.net, key))  # type: ignore[return-value]

    def subscribe(self, expr: str, callback: OnSample, *, inline: bool = True) -> Declared:
        return self._entry("sub", expr, callback)

    def observe(self, expr: str, callback: OnSample) -> Declared:
        """Called back inside the publisher's put, at the same virtual time (a recorder's
        own delivery on the clock was 3 % of the 50-car city); its node's ingress limits do
        not apply."""
        return self._entry("tap", expr, callback)

    def downsample(self, rates: dict[str, float]) -> None:
        if rates:
            self.net._ingress[self._node] = _Downsampler(rates)

    def fifo(self, expr: str, capacity: int) -> Fifo:
        queue: deque[tuple[str, bytes]] = deque()
        entry = self._entry("sub", expr, lambda key, payload: queue.append((key, payload)))
        return _Fifo(entry, queue)

    def put(self, key: str, payload: bytes) -> None:
        self.net.put(key, payload)

    def queryable(self, key: str, handler: OnQuery) -> Declared:
        return self._entry("query", key, handler)

    def get(self, expr: str, payload: bytes, timeout_s: float) -> list[Reply]:
        return self.net.get(expr, payload)

    def token(self, key: str) -> Declared:
        entry = self._entry("token", key, None)
        self.net._token_changed(key, True)
        return entry

    def tokens(self, expr: str, timeout_s: float) -> list[str]:
        return self.net.tokens(expr)

    def watch_tokens(self, expr: str, callback: OnAlive) -> Declared:
        entry = self._entry("watch", expr, callback)
        for key in self.net.tokens(expr):  # history: the tokens present now
            self.clock.call_at(self.clock.now_ns(), self.net._tell, entry, key, True)
        return entry

    def serve_clock(self, key: str, node: str) -> Declared:
        return self._entry("clock", key, node)

    def read_clocks(self, expr: str, timeout_s: float) -> list[ClockSample]:
        """One clock for every node: offsets and round trips are 0."""
        return [ClockSample(e.fn, "sim", 0, 0) for e in self.net._matching("clock", expr)
                if not e.node.paused]

    def close(self) -> None:
        for d in reversed(self._mine):
            d.close()
        self._mine.clear()

