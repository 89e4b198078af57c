"""`minicity bench link --json`: one-way latency between two processes, 200 B messages.

A publisher process stamps each message with its creation time; a subscriber process takes
receive time minus that stamp (one clock: same machine). Measured peer to peer, through the
router (client mode, what the experiment runner uses) and through a router over mutual TLS (a
secured lab's links: `via_router_tls`) side by side in one run; the top-level `p50_ms` and
`p99_ms` are the peer-to-peer path. Encoding, validation and the fault layer are included.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import msgspec
import yaml

from lab.bench import emit
from lab.localnet import LocalNet, free_port
from minicity.arguments import Integer, Real
from minicity.config import LinkConfig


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


def _tls_net(folder: Path) -> tuple[LocalNet, Path]:
    """A router on loopback speaking mutual TLS, and the link config of its clients."""
    from lab.tls import LabCa

    host = LabCa(folder / "tls").issue("main", ["127.0.0.1"])
    endpoint = f"tls/127.0.0.1:{free_port()}"
    files = {}
    for user, cfg in (("router-main", LinkConfig(mode="router", connect=[], listen=[endpoint],
                                                 zenoh=host.zenoh(True))),
                      ("tool-ops", LinkConfig(mode="client", connect=[endpoint], listen=[],
                                              zenoh=host.zenoh(False)))):
        files[user] = folder / f"{user}.yaml"
        files[user].write_text(yaml.safe_dump(msgspec.to_builtins(cfg), sort_keys=False))
    return LocalNet(folder / "logs", endpoint=endpoint, credentials=files), files["tool-ops"]


def run(args: argparse.Namespace) -> int:
    with LocalNet() as net:
        peer = _measure(net, "peer", args.count, args.rate, args.size,
                        ["--mode", "peer", "--listen", "tcp/127.0.0.1:0"])
        routed = _measure(net, "client", args.count, args.rate, args.size, ["--mode", "client"])
    with tempfile.TemporaryDirectory(prefix="minicity-tls-") as tmp:
        tls_net, client = _tls_net(Path(tmp))
        with tls_net:
            tls = _measure(tls_net, "tls", args.count, args.rate, args.size,
                           ["--mode", "client", "--link-config", str(client)])
    emit({
        "bench": "link",
        "payload_bytes": args.size,
        "count": args.count,
        "rate_hz": args.rate,
        "p50_ms": peer["p50_ms"],
        "p99_ms": peer["p99_ms"],
        "peer": peer,
        "via_router": routed,
        "via_router_tls": tls,
        "tls_added_ms": {k: round(tls[k] - routed[k], 4) for k in ("p50_ms", "p99_ms")},
    })
    return 0
