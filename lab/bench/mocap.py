"""`minicity bench mocap --bodies 60 --json`: the emulated mocap bridge at full load.

Three processes on a private loopback network: a truth process publishes TruthPose for every
body at `--truth-rate` (standing in for the car emulators, but all bodies at the same instant,
which routers batch; 60 emulators at their own phases cost the bridge more: docs/mocap.md),
the bridge runs the emulated camera at `--rate` with the default noise, `--latency-ms` of
emulated latency and no dropouts, and this process subscribes to every pose. The processes
are Zenoh peers, the link's default, so a pose goes straight from the bridge to its subscriber;
with `--via-router` they are clients of the router, as a one-machine run's are, and a pose
takes two hops. Measured over `--duration` seconds after `--warmup`:

- `p99_latency_ms`: receipt − capture time − the pose's own `latency_ns` (the configured
  latency), i.e. what the bridge and the link add between the exposure — for which the truth
  is carried forward — and the pose reaching a subscriber in another process (which stamps
  each pose as it arrives and decodes them all at the end); split into `p99_in_bridge_ms`
  (due → the pose's header stamp, taken as it is encoded, just before its frame's `put`s) and
  `p99_on_link_ms` (stamp → arrival);
- `cpu_pct`: the bridge process's CPU time over the window, in % of one core;
- `rate_hz_min`: the fewest frames any body had in any whole second of capture time.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import defaultdict

import psutil

from lab.bench import emit
from lab.localnet import LocalNet
from minicity.arguments import Integer, Real
from minicity.link import Link
from minicity.stats import percentile
from schemas import codec
from schemas.keys import MOCAP
from schemas.vehicle import MocapPose


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--bodies", type=Integer(1, 1000), default=60, help="rigid bodies")
    parser.add_argument("--rate", type=Real(above=0, hi=1000), default=100.0,
                        help="camera frames/s")
    parser.add_argument("--truth-rate", type=Real(above=0, hi=1000), default=50.0,
                        help="truth messages/s/body (the car emulator's default)")
    parser.add_argument("--latency-ms", type=Real(0, 1000), default=5.0,
                        help="emulated latency [ms]")
    parser.add_argument("--viz-rate", type=Real(0, 1000), default=25.0,
                        help="Foxglove poses/s/body")
    parser.add_argument("--duration", type=Real(2, 3600), default=10.0, help="[s] measured")
    parser.add_argument("--warmup", type=Real(0, 600), default=2.0, help="[s] before measuring")
    parser.add_argument("--via-router", action="store_true",
                        help="every process a client of the router, as in a one-machine run "
                        "(default: peers, the link's default, so a pose takes one hop)")


def _config(bodies: int, rate: float, latency_ms: float, viz_rate: float) -> str:
    lines = [
        f"rate_hz: {rate}",
        f"emulation: {{latency_ms: {latency_ms}, seed: 1}}",
        f"viz: {{rate_hz: {viz_rate}}}",
        "bodies:",
    ]
    lines += [f"  - {{id: car{i}, max_speed: 1.5}}" for i in range(bodies)]
    return "\n".join(lines) + "\n"


def _rates(samples: list[tuple[int, str, int, int, int]], rate: float) -> list[int]:
    """Frames per body in each whole second of capture time (the first and last cut off). A
    window of about 2 s may hold no whole second (10.005–11.995 s): then each body's frames
    over the span, as a rate (never nothing, so the report is always whole)."""
    per: dict[tuple[str, int], int] = defaultdict(int)
    seconds = [capture // 1_000_000_000 for _, _, _, capture, _ in samples]
    first, last = min(seconds) + 1, max(seconds) - 1
    bodies = {body for _, body, _, _, _ in samples}
    if first > last:
        captures = [capture for _, _, _, capture, _ in samples]
        span_s = (max(captures) - min(captures)) / 1e9 + 1.0 / rate
        counts: dict[str, int] = defaultdict(int)
        for _, body, _, _, _ in samples:
            counts[body] += 1
        return [round(counts[b] / span_s) for b in bodies]
    for (_, body, _, _, _), sec in zip(samples, seconds, strict=True):
        if first <= sec <= last:
            per[body, sec] += 1
    return [per.get((b, sec), 0) for b in bodies for sec in range(first, last + 1)]


def run(args: argparse.Namespace) -> int:
    with LocalNet(mode="client" if args.via_router else "peer") as net:
        cfg = net.group.log_dir / "mocap.yaml"
        cfg.write_text(_config(args.bodies, args.rate, args.latency_ms, args.viz_rate))
        run_s = args.warmup + args.duration
        with Link(net.config, "bench", "mocap") as link:
            arrivals = link.log_arrivals(link.keys.expr(MOCAP))
            link.ready()
            truth = net.group.spawn("truth", [
                sys.executable, "-m", "mocap_bridge.truthgen", "--bodies", str(args.bodies),
                "--rate", str(args.truth_rate), "--duration", str(run_s + 10),
            ])
            truth.wait_output("ready", 30)
            bridge = net.spawn("bridge", "mocap", str(cfg), "--duration", str(run_s + 1))
            bridge.wait_output("ready", 30)
            proc = psutil.Process(bridge.pid)
            time.sleep(args.warmup)
            arrivals.take()  # the warm-up's
            cpu0, t0 = proc.cpu_times(), time.monotonic()
            time.sleep(args.duration)
            cpu1, t1 = proc.cpu_times(), time.monotonic()
            received = arrivals.take()
            net.group.wait(bridge, 30)
            summary = bridge.last_json()
    decode = codec.decoder(MocapPose).decode
    poses = [(recv, decode(payload)) for recv, payload in received]
    samples = [(recv, m.body, m.frame, m.capture_ns, m.latency_ns) for recv, m in poses]
    sent = [m.header.stamp_ns for _, m in poses]  # when the bridge encoded it, to put it
    busy = (cpu1.user + cpu1.system) - (cpu0.user + cpu0.system)
    extra_ms = sorted((r - c - lat) / 1e6 for r, _, _, c, lat in samples)
    in_bridge_ms = sorted(
        (put - c - lat) / 1e6 for (_, _, _, c, lat), put in zip(samples, sent, strict=True)
    )
    on_link_ms = sorted((r - put) / 1e6 for (r, *_), put in zip(samples, sent, strict=True))
    rates = _rates(samples, args.rate) if samples else [0]
    emit({
        "bench": "mocap",
        "bodies": args.bodies,
        "rate_hz": args.rate,
        "truth_rate_hz": args.truth_rate,
        "latency_ms_configured": args.latency_ms,
        "viz_rate_hz": args.viz_rate,
        "link": "router" if args.via_router else "peer",
        "duration_s": round(t1 - t0, 2),
        "poses": len(samples),
        "p50_latency_ms": round(percentile(extra_ms, 0.50), 3),
        "p99_latency_ms": round(percentile(extra_ms, 0.99), 3),
        "max_latency_ms": round(extra_ms[-1], 3) if extra_ms else 0.0,
        "p50_in_bridge_ms": round(percentile(in_bridge_ms, 0.50), 3),  # due → stamp
        "p99_in_bridge_ms": round(percentile(in_bridge_ms, 0.99), 3),
        "p50_on_link_ms": round(percentile(on_link_ms, 0.50), 3),  # stamp → arrival
        "p99_on_link_ms": round(percentile(on_link_ms, 0.99), 3),
        "cpu_pct": round(100 * busy / (t1 - t0), 1),
        "rate_hz_min": min(rates),
        "rate_hz_mean": round(sum(rates) / len(rates), 2),
        "bridge": {k: summary[k] for k in ("published", "rejected", "truth")},
    })
    return 0
