"""The emulated bridge across real processes: a truth process standing in for the car
emulators, the bridge in its own process, and this test subscribing to what it publishes."""

from __future__ import annotations

import math
import os
import statistics
import sys
import threading
import time
from collections import defaultdict

import pytest
from mocap_helpers import Collector, gaps, write

from minicity.geometry import quaternion_yaw
from minicity.link import Link
from mocap_bridge.truthgen import circle_pose
from schemas import codec
from schemas.header import Header
from schemas.keys import TRUTH
from schemas.vehicle import TruthPose

pytestmark = pytest.mark.hil  # real processes, Zenoh sessions or sockets

MS = 1_000_000  # [ns]


def test_emulated_stream_rate_noise_latency_and_dropouts(link_env, tmp_path):
    cfg = write(tmp_path, """
rate_hz: 100
emulation:
  noise: {position_mm: 0.5, yaw_deg: 0.1}
  latency_ms: 20
  dropouts: {rate: 0.05, burst_min: 3, burst_max: 6}
  seed: 7
viz: {rate_hz: 25}
bodies: [{id: car0}, {id: car1}, {id: car2}, {id: car3}]
""")
    with Link(link_env.config, "test", "watch") as link:
        seen = Collector(link)
        truth = link_env.group.spawn("truth", [
            sys.executable, "-m", "mocap_bridge.truthgen", "--bodies", "4", "--rate", "200",
            "--duration", "30",
        ])
        truth.wait_output("ready")
        bridge = link_env.spawn("bridge", "mocap", cfg, "--duration", "4")
        assert link_env.group.wait(bridge, 30) == 0, bridge.stderr_tail()
        time.sleep(0.05)
    summary = bridge.last_json()
    assert set(seen.poses) == {"car0", "car1", "car2", "car3"}
    residuals: dict[str, list[float]] = defaultdict(list)
    burst_lengths: list[int] = []
    missing = total = 0
    for body, got in seen.poses.items():
        i = int(body.removeprefix("car"))
        frames = [m.frame for _, m in got]
        assert frames == sorted(frames) and len(set(frames)) == len(frames)
        first = got[0][1]
        for recv, m in got:
            # On the camera's grid, whatever the truth's timing; with the configured latency.
            assert (m.capture_ns - first.capture_ns) == (m.frame - first.frame) * 10 * MS
            assert m.latency_ns == 20 * MS and m.origin == "virtual" and m.tracked
            assert recv - m.capture_ns >= 20 * MS
            x, y, yaw, _ = circle_pose(i, m.capture_ns * 1e-9)
            residuals["x"].append(m.x - x)
            residuals["y"].append(m.y - y)
            residuals["z"].append(m.z)
            q_yaw = quaternion_yaw(m.qx, m.qy, m.qz, m.qw)
            residuals["yaw"].append(math.remainder(q_yaw - yaw, 2 * math.pi))
        span_s = (got[-1][1].capture_ns - first.capture_ns) * 1e-9
        # Rate: exposures at 100 Hz, of which the occluded ones are missing.
        assert (frames[-1] - frames[0]) / span_s == pytest.approx(100.0)
        assert 85 < len(got) / ((got[-1][0] - got[0][0]) * 1e-9) < 101
        burst_lengths += gaps(frames)
        missing += frames[-1] - frames[0] + 1 - len(frames)
        total += frames[-1] - frames[0] + 1
        delays = sorted(recv - m.capture_ns - m.latency_ns for recv, m in got)
        assert delays[len(delays) // 2] < 10 * MS  # the median pose: on time, give or take
    for axis in ("x", "y", "z"):
        assert abs(statistics.fmean(residuals[axis])) < 1e-4
        assert 0.43e-3 < statistics.pstdev(residuals[axis]) < 0.57e-3, axis
    assert 0.086 < math.degrees(statistics.pstdev(residuals["yaw"])) < 0.114
    # Dropouts: gaps of exactly the configured burst lengths, about 5 % of the frames. (A
    # bridge starved of CPU for over 50 ms skips exposures, and says so: allow for those.)
    odd = [g for g in burst_lengths if not 3 <= g <= 6]
    assert burst_lengths and len(odd) <= summary["truth"]["skipped"], burst_lengths
    assert 0.01 < missing / total < 0.12
    assert summary["truth"]["occluded"] >= missing
    # Foxglove twins at 25 Hz, and a health report that agrees.
    assert seen.viz and {getattr(v, "frame_id", "world") for v in seen.viz} == {"world"}
    poses = sum(len(g) for g in seen.poses.values())
    assert 0.35 < 2 * len(seen.viz) / poses / 2 < 0.65  # every 4th frame, pose + transform
    last = seen.health[-1]
    assert last.source == "emulated" and last.connected
    assert {b.body: b.status for b in last.bodies} == dict.fromkeys(seen.poses, "ok")
    assert all(80 <= b.rate_hz <= 101 and b.bursts >= 0 for b in last.bodies)
    assert summary["published"] >= poses


def test_garbage_truth_and_implausible_jumps_are_rejected_and_counted(link_env, tmp_path):
    cfg = write(tmp_path, """
emulation: {latency_ms: 2, noise: {position_mm: 0.5, yaw_deg: 0.1}}
bodies: [{id: car0, max_speed: 1.0}, {id: car1, max_speed: 1.0}]
""")
    home = {"car0": (1.0, 1.0), "car1": (3.0, 1.0)}
    stop = threading.Event()
    teleport = threading.Event()
    quiet = threading.Event()  # the stream pauses while the 2 MiB payload drains
    with Link(link_env.config, "test", "emu") as link:
        seen = Collector(link)
        pubs = {b: link.publisher(TRUTH, body=b) for b in home}
        bridge = link_env.spawn("bridge", "mocap", cfg, "--duration", "3")
        bridge.wait_output("ready")

        def emulate() -> None:  # two still cars at 200 Hz; car1 briefly 5 m off
            while not stop.is_set():
                for body, pub in pubs.items():
                    if quiet.is_set():
                        break
                    x, y = home[body]
                    if body == "car1" and teleport.is_set():
                        x += 5.0
                    pub.put(TruthPose(pub.header(), body, x, y, 0.0))
                time.sleep(0.005)

        thread = threading.Thread(target=emulate)
        thread.start()
        try:
            time.sleep(1.0)
            key = link.keys.key(TRUTH, body="car0")
            garbage = [
                os.urandom(64),
                b"",
                b'{"header": {"source": "x", "seq": 0, "stamp_ns": 1}, "body": "car0", '
                b'"x": NaN, "y": 0, "yaw": 0}',
                b'{"header": {"source": 1, "seq": "a", "stamp_ns": -1}, "body": "car0"}',
            ]
            for payload in garbage:
                link.put_raw(key, payload)
            quiet.set()  # else a pose queued behind its fragments could arrive stale
            link.put_raw(key, b"x" * (2 << 20))  # 2 MiB
            time.sleep(0.1)  # its fragments fill the send queue: what follows could be dropped
            now = time.time_ns()  # the stamps of what follows, fresh when it arrives
            good = TruthPose(Header("test/emu", 10**6, now), "car0", 1.0, 1.0, 0.0)
            link.put_raw(key, codec.encode(TruthPose(good.header, "car1", 1.0, 1.0, 0.0)))
            link.put_raw(key, codec.encode(TruthPose(Header("t", 1, now - 10**9), "car0", 1, 1, 0)))
            link.put_raw(key, codec.encode(TruthPose(Header("t", 2, now + 10**9), "car0", 1, 1, 0)))
            link.put_raw(key, codec.encode(good))
            link.put_raw(key, codec.encode(good))  # the same message again
            link.put_raw(link.keys.key(TRUTH, body="car9"), codec.encode(good))  # not ours
            quiet.clear()
            time.sleep(0.3)
            teleport.set()
            time.sleep(0.025)
            teleport.clear()
            assert link_env.group.wait(bridge, 30) == 0, bridge.stderr_tail()
        finally:
            stop.set()
            thread.join()
    truth = bridge.last_json()["truth"]
    assert truth["bad_payload"] == len(garbage)
    assert truth["oversize"] == 1
    assert truth["mismatch"] == 1 and truth["stale"] == 1 and truth["future"] == 1
    assert truth["duplicate"] >= 1 and truth["unknown"] == 1
    summary = bridge.last_json()
    assert summary["rejected"].get("jump", 0) >= 1
    assert summary["bodies"]["car1"]["rejected"] == summary["rejected"]["jump"]
    # Nothing implausible got through, and the bridge went on publishing both cars.
    for body, got in seen.poses.items():
        x0, y0 = home[body]
        assert all(math.hypot(m.x - x0, m.y - y0) < 0.01 for _, m in got), body
        assert got[-1][0] - got[0][0] > 2.0e9
    assert "dropped bad truth payload" in bridge.stderr_tail(60)
