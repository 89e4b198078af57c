"""`minicity bench aerial --drones 10 --json`: Zenoh command → MAVLink setpoint, N drones.

On a private loopback network: N drone emulators (MAVLink on UDP, ground truth on Zenoh), N
aerial agents asking their autopilots for `--telemetry-hz` LOCAL_POSITION_NED and ATTITUDE,
the mocap bridge emulating the camera system from the emulators' truth (the agents forward
their drone's pose as VISION_POSITION_ESTIMATE, without which the autopilots would not fly),
and this process standing in for the mainframe. Every drone takes off; then for `--seconds`
each is sent go-to commands at `--cmd-hz`, each to its own target (its height differs by
0.1 mm from every other's). A command's header is stamped just before it is put; each
emulator notes the receive time of every SET_POSITION_TARGET_LOCAL_NED it gets and prints
them at exit; a command's latency is the first setpoint carrying its target minus its stamp
(one clock: same machine).

Keys: `p99_cmd_latency_ms` (and p50, max, how many matched), `cpu_pct` — the emulators' and
agents' CPU over the window in % of one core (`cpu_pct_all` adds the bridge and the router),
`telemetry_hz` — the position messages each agent received per second.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import time
from pathlib import Path

import psutil

from drones.client import CommandHandle, DroneClient
from lab.bench import cpu_seconds, emit
from lab.localnet import LocalNet
from minicity.arguments import Integer, Real
from minicity.link import Link
from minicity.stats import percentile
from minicity.supervisor import Child
from schemas.aerial import DroneStatus

NS = 1_000_000_000
SPACING_M = 0.6  # [m] between the drones' start points


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--drones", type=Integer(1, 250), default=10)
    parser.add_argument("--seconds", type=Real(above=0, hi=3600), default=10.0,
                        help="measurement window [s]")
    parser.add_argument("--cmd-hz", type=Real(above=0, hi=100), default=5.0,
                        help="go-to commands/s per drone")
    parser.add_argument("--telemetry-hz", type=Real(0.1, 400),
                        default=50.0)
    parser.add_argument("--height", type=Real(above=0, hi=2.5), default=1.0,
                        help="takeoff height [m]")


def _udp_port() -> int:
    """A UDP port on 127.0.0.1 nobody uses now (so parallel runs do not collide)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _start(net: LocalNet, n: int, telemetry_hz: float) -> tuple[list[Child], list[Child], Child]:
    cfg = Path(net.group.log_dir) / "mocap.json"
    cfg.write_text(json.dumps({"bodies": [{"id": f"drone{i}"} for i in range(1, n + 1)],
                               "viz": {"rate_hz": 0}}))
    mocap = net.spawn("mocap", "mocap", str(cfg), expected_exit=False)
    emulators, agents = [], []
    for i in range(1, n + 1):
        port = _udp_port()
        emulators.append(net.spawn(
            f"emu{i}", "drone-emulator", "--drone", str(i), "--mavlink",
            f"udpin:127.0.0.1:{port}", "--x", f"{(i - 1) * SPACING_M:.2f}", "--seed", str(i),
            "--log-setpoints", expected_exit=False))
        agents.append(net.spawn(
            f"aerial{i}", "aerial-agent", "--drone", str(i), "--mavlink",
            f"udpout:127.0.0.1:{port}", "--telemetry-hz", str(telemetry_hz),
            expected_exit=False))
    return emulators, agents, mocap


def run(args: argparse.Namespace) -> int:
    n = args.drones
    load_before = os.getloadavg()
    with LocalNet() as net:
        emulators, agents, mocap = _start(net, n, args.telemetry_hz)
        with Link(net.config, "bench", "aerial") as link:
            clients = [DroneClient(link, str(i)) for i in range(1, n + 1)]
            link.ready()
            for c in clients:
                c.wait_ready(60.0)
            ups = [c.takeoff(args.height) for c in clients]
            for h in ups:
                r = h.wait(60.0)
                if r.outcome != "completed":
                    raise RuntimeError(f"takeoff {h.id}: {r.outcome} {r.reason}")
            rx0 = [c.status.mavlink_rx if c.status else 0 for c in clients]
            procs = [psutil.Process(c.pid) for c in emulators + agents]
            others = [psutil.Process(mocap.pid), psutil.Process(net.router.pid)]  # type: ignore[union-attr]
            cpu0, other0, t0 = cpu_seconds(procs), cpu_seconds(others), time.monotonic()
            sent: list[tuple[int, int, float]] = []  # (drone, stamp, target height)
            period = 1.0 / (args.cmd_hz * n)
            k = 0
            next_t = time.monotonic()
            while time.monotonic() - t0 < args.seconds:
                i = k % n
                z = args.height + 1e-4 * (k // n + 1)
                x = i * SPACING_M + 0.1 * ((k // n) % 2)
                h: CommandHandle = clients[i].goto(x, 0.0, z)
                sent.append((i + 1, h.cmd.header.stamp_ns, z))
                k += 1
                next_t += period
                time.sleep(max(0.0, next_t - time.monotonic()))
            wall = time.monotonic() - t0
            busy, busy_other = cpu_seconds(procs) - cpu0, cpu_seconds(others) - other0
            statuses: list[DroneStatus | None] = [c.status for c in clients]
        rx_hz = [((s.mavlink_rx if s else 0) - r0) / wall for s, r0 in zip(statuses, rx0,
                                                                          strict=True)]
        for c in emulators + agents + [mocap]:
            c.popen.terminate()
        setpoints: dict[int, list[list[float]]] = {}
        for i, c in enumerate(emulators, start=1):
            net.group.wait(c, 30)
            setpoints[i] = c.last_json()["setpoints"]
        for c in agents + [mocap]:
            net.group.wait(c, 30)
    samples: list[tuple[float, int, float]] = []  # (since the first command [s], drone, ms)
    missing = 0
    for drone, stamp, z in sent:
        rows = setpoints[drone]
        hit = next((r[0] for r in rows if r[0] >= stamp and abs(-r[3] - z) < 2e-5), None)
        if hit is None:
            missing += 1
        else:
            samples.append(((stamp - sent[0][1]) / NS, drone, (hit - stamp) / 1e6))
    latencies = sorted(ms for _, _, ms in samples)
    worst = sorted(samples, key=lambda s: -s[2])[:5]
    load_after = os.getloadavg()
    emit({
        "bench": "aerial",
        "drones": n,
        "processes": 2 * n + 2,
        "seconds": round(wall, 2),
        "commands": len(sent),
        "matched": len(latencies),
        "missing": missing,
        "p50_cmd_latency_ms": round(percentile(latencies, 0.50), 3),
        "p99_cmd_latency_ms": round(percentile(latencies, 0.99), 3),
        "max_cmd_latency_ms": round(latencies[-1], 3) if latencies else None,
        "worst": [[round(t, 2), d, round(ms, 2)] for t, d, ms in worst],  # [s, drone, ms]
        "cpu_pct": round(100.0 * busy / wall, 1),
        "cpu_pct_per_drone": round(100.0 * busy / wall / n, 2),
        "cpu_pct_all": round(100.0 * (busy + busy_other) / wall, 1),
        "telemetry_hz": args.telemetry_hz,
        "mavlink_rx_hz_per_agent": round(sum(rx_hz) / n, 1),
        "loadavg_before": [round(x, 2) for x in load_before],
        "loadavg_after": [round(x, 2) for x in load_after],
        "cores": psutil.cpu_count(),
    })
    return 0
