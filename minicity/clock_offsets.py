"""Clock offsets between hosts, measured through Zenoh's hybrid logical clock (HLC).

Every process answers `admin/clock/<kind>/<id>` with a reply stamped by its session's HLC,
whose physical part is the host's wall clock. The asker notes its own clock when it sends the
query (t1) and when each reply arrives (t3): the host is `remote − (t1 + t3)/2` ahead, within
half the round trip (NTP's estimate; the round trip is reported with it). Across machines the
lab runs chrony/PTP, and the mainframe's safety monitor stops a run whose offsets drift.

`MINICITY_CLOCK_SKEW_MS` makes a process's readings that much ahead: a rehearsal knob for the
monitor (a deployment plan's `clock_skew_ms`), as no clock can be set per namespace here.
"""

from __future__ import annotations

import datetime
import os
import socket
import time
from collections import deque
from dataclasses import dataclass

import zenoh

from schemas import codec
from schemas.admin import ClockReading


@dataclass(frozen=True, slots=True)
class ClockSample:
    node: str
    host: str
    offset_ns: int  # how far the host's clock is ahead of the asker's
    rtt_ns: int


class ClockFilter:
    """Per host, the exchange with the shortest round trip over the last `window` rounds
    (NTP's clock filter): a slow reply's error, up to half its round trip, is not taken while
    a fast one is at hand. All processes of a host count, as they share its clock."""

    def __init__(self, window: int = 8) -> None:
        self.window = window
        self._rounds: dict[str, deque[ClockSample]] = {}

    def add(self, samples: list[ClockSample]) -> dict[str, ClockSample]:
        """One round's samples in; every host's current best out."""
        best: dict[str, ClockSample] = {}
        for c in samples:
            if c.host not in best or c.rtt_ns < best[c.host].rtt_ns:
                best[c.host] = c
        for host, c in best.items():
            self._rounds.setdefault(host, deque(maxlen=self.window)).append(c)
        return {h: min(r, key=lambda c: c.rtt_ns) for h, r in self._rounds.items()}


def host_name() -> str:
    """The host a process runs on: MINICITY_HOST (a deployment's name), else the hostname."""
    return os.environ.get("MINICITY_HOST") or socket.gethostname()


def skew() -> datetime.timedelta:
    try:
        return datetime.timedelta(milliseconds=float(os.environ.get("MINICITY_CLOCK_SKEW_MS")
                                                     or 0.0))
    except ValueError:
        return datetime.timedelta(0)


def offset_ns(t_send: int, remote: int, t_recv: int) -> int:
    """The remote clock's lead over ours, from one exchange (NTP's offset estimate)."""
    return remote - (t_send + t_recv) // 2


def serve_clock(session: zenoh.Session, key: str, node: str) -> zenoh.Queryable:
    """Answer clock queries on `key` with an HLC-stamped reply."""
    reading = codec.encode(ClockReading(node, host_name()))
    lead = skew()

    def on_query(query: zenoh.Query) -> None:
        with query:
            ts = session.new_timestamp()
            if lead:
                ts = zenoh.Timestamp(ts.get_time() + lead, ts.get_id())
            query.reply(key, reading, encoding=zenoh.Encoding.APPLICATION_JSON, timestamp=ts)

    return session.declare_queryable(key, on_query)


def read_clocks(session: zenoh.Session, expr: str, timeout_s: float) -> list[ClockSample]:
    """One exchange with every process answering on `expr`; unstamped or bad replies are
    left out."""
    t_send = time.time_ns()
    replies = session.get(expr, timeout=timeout_s, target=zenoh.QueryTarget.ALL,
                          consolidation=zenoh.ConsolidationMode.NONE)
    out = []
    for reply in replies:
        t_recv = time.time_ns()
        ok = reply.ok
        if ok is None or ok.timestamp is None:
            continue
        try:
            who = codec.decode(ok.payload.to_bytes(), ClockReading)
        except ValueError:
            continue
        remote = ok.timestamp.get_time_as_ntp64().as_nanos()
        out.append(ClockSample(who.node, who.host, offset_ns(t_send, remote, t_recv),
                               t_recv - t_send))
    return out
