"""`minicity bench link --json`: one-way latency between two processes, 200 B messages.

A publisher process stamps each message with its creation time; a subscriber process takes
receive time minus that stamp (one clock: same machine). Measured peer to peer and through the
router (client mode, what the experiment runner uses) side by side in one run; the top-level
`p50_ms` and `p99_ms` are the peer-to-peer path. Encoding, validation and the fault layer are
included.
"""

from __future__ import annotations

import argparse

from lab.bench import emit
from lab.localnet import LocalNet
from minicity.arguments import Integer, Real


def _measure(net: LocalNet, name: str, count: int, rate: float, size: int,
             mode: list[str]) -> dict[str, float]:
    sub = net.spawn(f"sub-{name}", "probe", "sub", "--expect", str(count), "--duration", "120",
                    *mode)
    sub.wait_output("ready", 30)
    pub = net.spawn(f"pub-{name}", "probe", "pub", "--count", str(count), "--rate", str(rate),
                    "--size", str(size), *mode)
    net.group.wait(pub, 120)
    net.group.wait(sub, 120)
    (stats,) = sub.last_json()["streams"].values()
    return {k: stats[k] for k in ("p50_ms", "p99_ms", "mean_ms", "received", "lost")}


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--count", type=Integer(1), default=5000, help="messages per path")
    parser.add_argument("--rate", type=Real(above=0), default=1000.0, help="messages/s")
    parser.add_argument("--size", type=Integer(0, 1 << 24), default=200, help="payload bytes")


def run(args: argparse.Namespace) -> int:
    with LocalNet() as net:
        peer = _measure(net, "peer", args.count, args.rate, args.size,
                        ["--mode", "peer", "--listen", "tcp/127.0.0.1:0"])
        routed = _measure(net, "client", args.count, args.rate, args.size, ["--mode", "client"])
    emit({
        "bench": "link",
        "payload_bytes": args.size,
        "count": args.count,
        "rate_hz": args.rate,
        "p50_ms": peer["p50_ms"],
        "p99_ms": peer["p99_ms"],
        "peer": peer,
        "via_router": routed,
    })
    return 0
