"""`minicity demo --out DIR`: a short live demo of the link, fault injection and the recorder.

On a private loopback network: a router, a recorder, two receivers of the same stream and one
sender. Halfway, a fault rule (delay, jitter, loss) is set at runtime for one receiver only;
the demo prints what each receiver saw before and after, and what the MCAP file holds.
Everything runs as separate OS processes, exactly as the lab's processes do.
"""

from __future__ import annotations

import argparse
import json
import signal
import time
from collections import Counter
from pathlib import Path

from mcap.reader import make_reader

from lab.localnet import LocalNet
from minicity.arguments import Real, out_dir
from minicity.link import Link
from minicity.shell import setup_logging


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=out_dir, default="out/demo",
                        help="directory for demo.mcap and logs")
    parser.add_argument("--rate", type=Real(above=0, hi=100_000), default=500.0, help="messages/s")
    parser.add_argument("--seconds", type=Real(above=0, hi=3600), default=3.0, help="per phase")


def _phase(net: LocalNet, name: str, count: int, rate: float) -> dict[str, dict[str, float]]:
    subs = {
        rx: net.spawn(f"{name}-{rx}", "probe", "sub", "--id", rx, "--stream", "demo",
                      "--duration", str(count / rate + 10), "--expect", str(count))
        for rx in ("clean", "faulty")
    }
    for s in subs.values():
        s.wait_output("ready", 30)
    pub = net.spawn(f"{name}-pub", "probe", "pub", "--stream", "demo", "--count", str(count),
                    "--rate", str(rate), "--id", "sender")
    net.group.wait(pub, count / rate + 30)
    out = {}
    for rx, s in subs.items():
        s.popen.send_signal(signal.SIGTERM)
        net.group.wait(s, 30)
        streams = s.last_json()["streams"]
        st = streams.get("probe/sender", {"unique": 0, "p50_ms": 0.0, "p99_ms": 0.0})
        out[rx] = {"received": st["unique"], "lost": count - st["unique"],
                   "p50_ms": round(st["p50_ms"], 3), "p99_ms": round(st["p99_ms"], 3)}
    return out


def run(args: argparse.Namespace) -> int:
    setup_logging()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    mcap_path = out / "demo.mcap"
    count = int(args.rate * args.seconds)
    print(f"minicity demo: private network, {count} messages per phase at {args.rate:.0f} Hz")
    with LocalNet(out / "logs") as net:
        rec = net.spawn("recorder", "record", str(mcap_path), "--id", "rec", expected_exit=False)
        with Link(net.client_config, "cli", "demo", follow_faults=False) as link:
            while ("recorder", "rec") not in link.alive():
                time.sleep(0.05)
        before = _phase(net, "clean", count, args.rate)
        rule = net.spawn("faults", "faults", "set", f"{net.prefix}/bench/**", "--nodes",
                         "probe/faulty", "--delay-ms", "40", "--jitter-ms", "5", "--loss", "0.1",
                         "--seed", "1")
        net.group.wait(rule, 30)
        print("  " + rule.stdout().strip())
        after = _phase(net, "faulty", count, args.rate)
        rec.popen.send_signal(signal.SIGINT)
        net.group.wait(rec, 30)
    with open(mcap_path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        per_channel = Counter(c.topic for _, c, _ in reader.iter_messages())
    print(f"\n{'phase':<26} {'receiver':<8} {'received':>9} {'lost':>6} {'p50 ms':>8} "
          f"{'p99 ms':>8}")
    for phase, res in (("no faults", before), ("delay 40±5 ms, 10 % loss", after)):
        for rx, r in res.items():
            print(f"{phase:<26} {rx:<8} {r['received']:>9} {r['lost']:>6} {r['p50_ms']:>8} "
                  f"{r['p99_ms']:>8}")
    total = sum(per_channel.values())
    print(f"\n{mcap_path}: {total} messages on {len(per_channel)} channels, "
          f"{mcap_path.stat().st_size / 1024:.0f} KiB, "
          f"{len(summary.schemas) if summary else 0} schemas")
    for topic, n in sorted(per_channel.items()):
        print(f"  {n:>7}  {topic}")
    (out / "demo.json").write_text(json.dumps({"before": before, "after": after,
                                               "recorded": total}, indent=2))
    return 0
