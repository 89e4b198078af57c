"""`minicity probe pub|sub`: measure a link the way the lab's traffic uses it.

`pub` sends numbered, stamped messages of a given size at a given rate; `sub` receives them
and reports, per sender, what arrived: count, rate, one-way latency (receive time minus the
header's creation time; one clock on one machine, chrony/PTP across machines), losses, gaps,
duplicates and reordering from the sequence numbers. Benchmarks, the demo and the tests use
it; a lab uses it to check a link before an experiment.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import threading
import time
from dataclasses import dataclass, field
from typing import Any

from minicity.arguments import Integer, Real
from minicity.config import add_link_args, link_config
from minicity.link import Link
from minicity.shell import setup_logging, stop_event
from minicity.stats import percentile
from schemas.admin import BenchSample
from schemas.keys import BENCH


@dataclass
class StreamStats:
    """What one subscriber saw of one sender's stream."""

    received: int = 0
    duplicates: int = 0
    reordered: int = 0
    max_seq: int = -1
    first_ns: int = 0
    last_ns: int = 0
    seen: set[int] = field(default_factory=set)
    latencies_ms: list[float] = field(default_factory=list)
    seqs: list[int] = field(default_factory=list)

    def add(self, seq: int, stamp_ns: int, recv_ns: int) -> None:
        if seq in self.seen:
            self.duplicates += 1
        else:
            self.seen.add(seq)
        if seq < self.max_seq:
            self.reordered += 1
        self.max_seq = max(self.max_seq, seq)
        self.received += 1
        self.first_ns = self.first_ns or recv_ns
        self.last_ns = recv_ns
        self.latencies_ms.append((recv_ns - stamp_ns) / 1e6)
        self.seqs.append(seq)

    def summary(self, keep_samples: bool) -> dict[str, Any]:
        lat = sorted(self.latencies_ms)
        unique = len(self.seen)
        expected = self.max_seq + 1
        span = (self.last_ns - self.first_ns) / 1e9
        out: dict[str, Any] = {
            "received": self.received,
            "unique": unique,
            "expected": expected,
            "lost": expected - unique,
            "duplicates": self.duplicates,
            "reordered": self.reordered,
            "rate_hz": (self.received - 1) / span if span > 0 else 0.0,
            "p50_ms": percentile(lat, 0.50),
            "p99_ms": percentile(lat, 0.99),
            "mean_ms": statistics.fmean(lat) if lat else 0.0,
            "std_ms": statistics.pstdev(lat) if len(lat) > 1 else 0.0,
        }
        if keep_samples:
            out["latencies_ms"] = self.latencies_ms
            out["seqs"] = self.seqs
        return out


def publish(
    link: Link,
    stream: str,
    count: int,
    rate_hz: float,
    size: int,
    wait_s: float = 10.0,
    stop: threading.Event | None = None,
    start_at: float = 0.0,
) -> int:
    """Send `count` BenchSamples of about `size` bytes at `rate_hz` (0: as fast as possible),
    once a subscriber is there and, if given, from Unix time `start_at` on."""
    pub = link.publisher(BENCH, stream=stream)
    pub.wait_matched(wait_s)
    if start_at and (wait := start_at - time.time()) > 0:
        time.sleep(wait)
    pad = "x" * max(0, size - 90)
    period = 1.0 / rate_hz if rate_hz > 0 else 0.0
    start = time.perf_counter()
    sent = 0
    for i in range(count):
        if stop is not None and stop.is_set():
            break
        if period:
            due = start + i * period
            while (now := time.perf_counter()) < due:
                if due - now > 0.002:
                    time.sleep(due - now - 0.001)
        pub.put(BenchSample(pub.header(), pad))
        sent += 1
    return sent


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("role", choices=["pub", "sub"])
    parser.add_argument("--stream", default="probe", help="bench/<stream> key (sub: * for all)")
    parser.add_argument("--count", type=Integer(1), default=1000, help="pub: messages to send")
    parser.add_argument("--rate", type=Real(0), default=1000.0, help="pub: messages/s (0: max)")
    parser.add_argument("--size", type=Integer(0, 1 << 24), default=200, help="pub: payload bytes")
    parser.add_argument(
        "--start-at",
        type=Real(0),
        default=0.0,
        metavar="UNIX_S",
        help="pub: start sending at this time (several publishers at once)",
    )
    parser.add_argument("--linger", type=Real(0, 600), default=0.3, metavar="S",
                        help="pub: stay S seconds after the last message so queued ones leave")
    parser.add_argument("--duration", type=Real(0), default=0.0, help="sub: stop after S s")
    parser.add_argument("--expect", type=Integer(0), default=0, help="sub: stop after N messages")
    parser.add_argument("--samples", action="store_true", help="sub: include every latency")
    parser.add_argument("--id", default=f"probe{os.getpid()}", help="process id on the link")
    add_link_args(parser)


def run(args: argparse.Namespace) -> int:
    setup_logging()
    stop = stop_event()
    with Link(link_config(args), "probe", args.id) as link:
        if args.role == "pub":
            link.ready()
            sent = publish(
                link,
                args.stream,
                args.count,
                args.rate,
                args.size,
                stop=stop,
                start_at=args.start_at,
            )
            # Zenoh may still hold messages back (a slow receiver pushes back on a reliable
            # stream); closing the session would discard them.
            time.sleep(args.linger)
            print(json.dumps({"sent": sent, "node": link.node}), flush=True)
            return 0
        streams: dict[str, StreamStats] = {}
        lock = threading.Lock()
        done = threading.Event()
        total = [0]

        def on_sample(msg: BenchSample) -> None:
            now = time.time_ns()
            with lock:
                st = streams.setdefault(msg.header.source, StreamStats())
                st.add(msg.header.seq, msg.header.stamp_ns, now)
                total[0] += 1
                if args.expect and total[0] >= args.expect:
                    done.set()

        params = {} if args.stream == "*" else {"stream": args.stream}
        sub = link.subscribe(BENCH, on_sample, **params)
        link.ready()
        print(json.dumps({"ready": link.node}), flush=True)
        deadline = time.monotonic() + args.duration if args.duration else None
        while not stop.is_set() and not done.is_set():
            if deadline and time.monotonic() > deadline:
                break
            stop.wait(0.02)
        time.sleep(0.05)
        with lock:
            result = {
                "node": link.node,
                "link": {
                    "received": sub.stats.received,
                    "delivered": sub.stats.delivered,
                    "bad_payload": sub.stats.bad_payload,
                    "fault_dropped": sub.stats.fault_dropped,
                },
                "streams": {k: v.summary(args.samples) for k, v in streams.items()},
            }
        sys.stdout.write(json.dumps(result) + "\n")
        sys.stdout.flush()
    return 0
