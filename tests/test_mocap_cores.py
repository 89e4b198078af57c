"""The bridge's pure cores, directly: camera clock, noise, latency and occlusion bursts;
plausibility; the health monitor; config rules; message and wire round trips."""

from __future__ import annotations

import argparse
import math
import random
import statistics
import subprocess
import sys

import pytest

from minicity.config import load_file
from minicity.errors import InputError
from minicity.geometry import quaternion_yaw, yaw_quaternion
from mocap_bridge.bridge import BridgeCore
from mocap_bridge.camera import (
    EmulatedCamera,
    Occlusion,
    TruthState,
    follow_truth,
    predict,
    wrap_angle,
)
from mocap_bridge.config import (
    Body,
    BridgeConfig,
    Dropouts,
    Emulation,
    Health,
    Noise,
    Plausibility,
    System,
    check,
)
from mocap_bridge.health import HealthMonitor
from mocap_bridge.messages import frame_transform, mocap_pose, pose_in_frame
from mocap_bridge.observation import Observation
from mocap_bridge.plausibility import PlausibilityCheck
from mocap_bridge.reader import ReaderFrame, ReaderStatus, decoder, encode
from mocap_bridge.truthgen import circle_pose
from schemas import codec, keys
from schemas.header import Header
from schemas.mocap import BodyHealth, MocapHealth
from schemas.vehicle import MocapPose
from vehicle_agent import emulator_cli
from vehicle_agent.body import Body as CarBody
from vehicle_agent.body import BodyParams

S = 1_000_000_000  # [ns] per second
MS = 1_000_000  # [ns] per millisecond
T0 = 1_700_000_000 * S  # a plausible Unix time on the grid


def camera(bodies=("a",), rate=100.0, start=T0, **emulation) -> EmulatedCamera:
    return EmulatedCamera(list(bodies), rate, Emulation(**emulation), start)


def still(x=1.0, y=2.0, yaw=0.3, stamp=T0) -> TruthState:
    return TruthState(x, y, 0.0, yaw, 0.0, 0.0, stamp)


def run_frames(cam: EmulatedCamera, truth, n: int) -> list[Observation]:
    """Step the camera exactly at its events for `n` exposures (truth refreshed each frame)."""
    out: list[Observation] = []
    while cam.exposures < n or cam.next_event_ns() < cam.exposure_ns(n):
        t = cam.next_event_ns()
        for body, st in truth.items():
            truth[body] = TruthState(st.x, st.y, st.z, st.yaw, st.v, st.yaw_rate, t)
        out += cam.step(t, truth)
    return out


# --- the emulated camera -------------------------------------------------------------------


def test_frames_are_on_the_clock_grid_not_when_truth_arrives():
    cam = camera(latency_ms=5.0, noise=Noise(0, 0))
    truth = {}
    got: list[tuple[int, Observation]] = []
    t = T0 - 3 * MS
    while t < T0 + 200 * MS:
        if (t // MS) % 7 == 0:  # truth every 7 ms, off the grid
            truth["a"] = still(stamp=t)
        got += [(t, o) for o in cam.step(t, truth)]
        t += 250_000  # the caller wakes every 0.25 ms
    frames = [o.frame for _, o in got]
    assert frames == list(range(frames[0], frames[0] + len(frames)))
    for t_step, o in got:
        assert o.capture_ns == T0 + o.frame * 10 * MS  # exposure on the grid
        assert o.latency_ns == 5 * MS
        assert 0 <= t_step - (o.capture_ns + 5 * MS) < 250_000  # released once its latency passed


def test_noise_has_the_configured_standard_deviation():
    cam = camera(noise=Noise(position_mm=0.5, yaw_deg=0.1), latency_ms=0.0)
    obs = run_frames(cam, {"a": still()}, 20_000)
    for axis, true in (("x", 1.0), ("y", 2.0), ("z", 0.0)):
        values = [getattr(o, axis) for o in obs]
        assert abs(statistics.fmean(values) - true) < 2e-5
        assert statistics.pstdev(values) == pytest.approx(0.5e-3, rel=0.03)
    yaws = [wrap_angle(quaternion_yaw(o.qx, o.qy, o.qz, o.qw) - 0.3) for o in obs]
    assert math.degrees(statistics.pstdev(yaws)) == pytest.approx(0.1, rel=0.03)


def test_occlusion_bursts_have_the_configured_lengths_and_rate():
    occ = Occlusion(Dropouts(rate=0.1, burst_min=3, burst_max=6), random.Random(1))
    hidden = [occ.step() for _ in range(100_000)]
    bursts, visible, run, seen = [], [], 0, 0
    for h in hidden:
        if h:
            if seen:
                visible.append(seen)
            seen = 0
            run += 1
        else:
            if run:
                bursts.append(run)
            run = 0
            seen += 1
    assert set(bursts) == {3, 4, 5, 6}  # every length in the range, none outside
    assert min(visible) >= 1  # bursts never merge
    assert sum(hidden) / len(hidden) == pytest.approx(0.1, abs=0.01)
    assert statistics.fmean(bursts) == pytest.approx(4.5, abs=0.15)


def test_occluded_bodies_are_left_out_of_their_frames():
    cam = camera(bodies=("a", "b"), dropouts=Dropouts(rate=0.2, burst_min=2, burst_max=2))
    obs = run_frames(cam, {"a": still(), "b": still()}, 2000)
    for body in ("a", "b"):
        frames = [o.frame for o in obs if o.body == body]
        gaps = [b - a - 1 for a, b in zip(frames, frames[1:], strict=False) if b - a > 1]
        assert gaps and set(gaps) == {2}
    assert cam.occluded == 2 * 2000 - len(obs)


def test_seeded_repeatable_and_per_body():
    def xs(seed: int, bodies: tuple[str, ...]) -> list[float]:
        cam = camera(bodies=bodies, seed=seed, dropouts=Dropouts(0.05))
        truth = {b: still() for b in bodies}
        return [o.x for o in run_frames(cam, truth, 300) if o.body == "a"]

    assert xs(1, ("a",)) == xs(1, ("a",))
    assert xs(1, ("a",)) != xs(2, ("a",))
    assert xs(1, ("a",)) == xs(1, ("a", "b"))  # adding a body leaves the others' noise alone


def test_truth_is_carried_forward_to_the_exposure_on_a_circle():
    cam = camera(noise=Noise(0, 0), latency_ms=0.0)
    held = None
    errors = []
    t = T0 - 20 * MS
    while t < T0 + 500 * MS:
        if (t - T0) % (7 * MS) == 0:  # truth at ~143 Hz, never on the camera grid
            x, y, yaw, v = circle_pose(0, t / S)
            held = follow_truth(held, x, y, 0.0, yaw, v, t)
        for o in cam.step(t, {"a": held} if held else {}):
            x, y, yaw, _ = circle_pose(0, o.capture_ns / S)
            errors.append((math.hypot(o.x - x, o.y - y),
                           abs(wrap_angle(quaternion_yaw(o.qx, o.qy, o.qz, o.qw) - yaw))))
        t += MS
    assert len(errors) >= 45
    assert max(e for e, _ in errors[2:]) < 1e-5  # [m] (up to 7 ms carried at 0.5 m/s, r 0.5 m)
    assert max(e for _, e in errors[2:]) < 1e-6  # [rad]


def test_stale_truth_is_not_seen_and_a_late_caller_catches_up_or_skips():
    cam = camera(truth_timeout_ms=50.0, latency_ms=0.0, noise=Noise(0, 0))
    truth = {"a": still(stamp=T0 - 60 * MS)}
    assert cam.step(T0, truth) == [] and cam.stale_truth == 1
    assert cam.step(T0 + 5 * MS, {}) == []  # between grid points: nothing due
    moving = {"a": TruthState(1.0, 0.0, 0.0, 0.0, 0.5, 0.0, T0 + 25 * MS)}
    obs = cam.step(T0 + 33 * MS, moving)  # 23 ms late: the missed exposures, all of them
    assert [o.frame for o in obs] == [1, 2, 3] and cam.skipped == 0
    assert [round(o.x, 6) for o in obs] == [0.9925, 0.9975, 1.0025]  # truth carried to each
    obs = cam.step(T0 + S + 3 * MS, {"a": still(stamp=T0 + S)})
    assert [o.frame for o in obs] == [96, 97, 98, 99, 100]  # the last 50 ms
    assert obs[-1].capture_ns == T0 + S and cam.skipped == 92  # older ones: stale, skipped


def test_latency_jitter_never_lets_frames_overtake():
    cam = camera(latency_ms=3.0, latency_jitter_ms=5.0, noise=Noise(0, 0))
    obs = run_frames(cam, {"a": still()}, 3000)
    releases = [o.capture_ns + o.latency_ns for o in obs]
    assert releases == sorted(releases)
    assert min(o.latency_ns for o in obs) >= 0
    assert len({o.latency_ns for o in obs}) > 100


# --- plausibility ----------------------------------------------------------------------------


def obs(frame: int, x: float = 0.0, *, t_ms: float | None = None, **kw) -> Observation:
    t = T0 + round((frame * 10 if t_ms is None else t_ms) * MS)
    q = kw.pop("q", (0.0, 0.0, 0.0, 1.0))
    return Observation("a", frame, t, 0, x, kw.pop("y", 0.0), kw.pop("z", 0.0), *q)


def plaus(**cfg) -> PlausibilityCheck:
    return PlausibilityCheck(Plausibility(**cfg), {"a": 1.0})


def test_plausibility_rejects_nan_quaternion_stale_future_duplicate_with_reasons():
    p = plaus()
    now = T0 + 100 * MS
    assert p.check(obs(10), now) is None
    assert p.check(obs(11, math.nan), now) == "nan"
    assert p.check(obs(11, q=(0.0, 0.0, 0.0, math.inf)), now) == "nan"
    assert p.check(obs(11, q=(0.0, 0.0, 0.0, 0.5)), now) == "quaternion"
    assert p.check(obs(11), now + 300 * MS) == "stale"
    assert p.check(obs(11), T0) == "future"
    assert p.check(obs(10), now) == "duplicate"  # the same frame again
    assert p.check(obs(9), now) == "duplicate"  # an older one (out of order)
    assert p.check(obs(11), now) is None
    assert {k: v for k, v in p.counts.items() if v} == {
        "nan": 2, "quaternion": 1, "stale": 1, "future": 1, "duplicate": 2,
    }


def test_plausibility_rejects_jumps_beyond_max_speed_but_allows_them_over_time():
    p = plaus(margin_m=0.02)
    assert p.check(obs(0), T0) is None
    assert p.check(obs(1, 0.029), T0 + 10 * MS) is None  # 1 m/s × 10 ms + 2 cm
    assert p.check(obs(2, 0.5), T0 + 20 * MS) == "jump"
    assert p.check(obs(3, 0.06), T0 + 30 * MS) is None  # back on track
    assert p.check(obs(300, 2.9), T0 + 3 * S) is None  # 2.87 m in 2.97 s at ≤ 1 m/s
    assert p.counts["jump"] == 1


def test_plausibility_relocks_onto_a_moved_body_but_not_onto_outliers():
    p = plaus(relock_frames=5)
    assert p.check(obs(0), T0) is None
    verdicts = [p.check(obs(k, 3.0), T0 + k * 10 * MS) for k in range(1, 7)]
    assert verdicts == ["jump"] * 4 + [None, None]  # carried to x = 3 m: re-locked
    assert p.relocks == 1
    q = plaus(relock_frames=5)
    assert q.check(obs(0), T0) is None
    for k in range(1, 40):  # wild outliers that disagree with each other never re-lock
        x = 0.0 if k % 2 else 3.0 + k
        q.check(obs(k, x), T0 + k * 10 * MS)
    assert q.relocks == 0 and q.counts["jump"] == 19


# --- health --------------------------------------------------------------------------------


def test_health_rate_band_loss_and_gaps():
    h = HealthMonitor({"a": ("virtual", 100.0)}, Health(window_s=1.0, lost_ms=500.0))
    t, frame = T0, 0

    def feed(seconds: float, every: int) -> None:
        nonlocal t, frame
        end = t + round(seconds * S)
        while t < end:
            if frame % every == 0:
                h.published(Observation("a", frame, t, 0, 0, 0, 0, 0, 0, 0, 1), t)
            frame += 1
            t += 10 * MS

    report, changes = h.report(t)
    assert report[0].status == "waiting" and changes == []
    feed(2.0, 1)
    report, changes = h.report(t)
    assert report[0].status == "ok" and report[0].rate_hz == pytest.approx(100, abs=1)
    assert changes == [("a", "waiting", "ok")]
    feed(2.0, 2)  # every other frame: 50 Hz
    report, changes = h.report(t)
    (b,) = report
    assert b.status == "low_rate" and b.rate_hz == pytest.approx(50, abs=1)
    assert changes == [("a", "ok", "low_rate")]
    assert b.bursts == 100 and b.dropouts == 100  # 100 single-frame gaps (one still open)
    completed = b.dropouts - b.gap
    report, changes = h.report(t + 300 * MS)
    (b,) = report
    assert b.gap == round(b.age_ms / 10) - 1 >= 30  # frames due since the last one, not come
    assert b.dropouts == completed + b.gap and b.bursts == 100  # the open gap counts once
    report, changes = h.report(t + 600 * MS)
    assert report[0].status == "lost" and changes == [("a", "low_rate", "lost")]


def test_bridge_core_counts_rejections_per_body_and_normalises():
    cfg = check(BridgeConfig(bodies=[Body(id="a", max_speed=1.0)]), "test")
    core = BridgeCore(cfg)
    good = Observation("a", 1, T0, 0, 0, 0, 0, 0, 0, 0, 1.02)
    assert core.accept(good, T0) and good.qw == pytest.approx(1.0)
    assert core.accepted == 0  # counted when it is sent
    core.published(good, T0)
    assert not core.accept(Observation("a", 2, T0 + 10 * MS, 0, 5, 0, 0, 0, 0, 0, 1), T0)
    assert not core.accept(Observation("zz", 3, T0, 0, 0, 0, 0, 0, 0, 0, 1), T0)
    msg, _ = core.report(Header("mocap/t", 0, T0 + 20 * MS), True, {}, {})
    assert msg.rejected == {"jump": 1} and msg.bodies[0].rejected == 1
    assert core.unknown == 1 and core.accepted == 1


# --- config --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "text, field",
    [
        ("bodies: []", "bodies"),
        ("bodies: [{id: a}, {id: a}]", "bodies[1].id"),
        ("bodies: [{id: 'a b'}]", "bodies[0].id"),
        ("bodies: [{id: a, speed: 3}]", "bodies[0]"),
        ("source: mixed\nsystem: {type: mock}\nbodies: [{id: a}]", "bodies[0].origin"),
        ("bodies: [{id: a, origin: physical}]", "bodies[0].origin"),
        ("source: motioncapture\nbodies: [{id: a}]", "system.type"),
        ("source: motioncapture\nsystem: {type: vicon}\nbodies: [{id: a}]", "system.hostname"),
        ("emulation: {dropouts: {burst_min: 5, burst_max: 2}}\nbodies: [{id: a}]",
         "emulation.dropouts.burst_min"),
        ("emulation: {dropouts: {rate: 0.9}}\nbodies: [{id: a}]", "emulation.dropouts.rate"),
        ("rate_hz: -5\nbodies: [{id: a}]", "rate_hz"),
        ("bodies: [{id: a}]\nhealth: {band: [1.1, 1.3]}", "health.band"),
        ("source: motioncapture\nsystem: {type: mock}\n"
         "bodies: [{id: a, name: X}, {id: b, name: X}]", "bodies[1].name"),
    ],
)
def test_bad_configs_name_the_field(tmp_path, text, field):
    path = tmp_path / "mocap.yaml"
    path.write_text(text + "\n")
    with pytest.raises(InputError) as err:
        check(load_file(path, BridgeConfig), str(path))
    assert err.value.source == str(path) and err.value.field.startswith(field), err.value


def test_origins_follow_the_source():
    cfg = check(BridgeConfig(bodies=[Body(id="a")], source="motioncapture",
                             system=System(type="mock")), "t")
    assert [b.id for b in cfg.physical()] == ["a"] and cfg.virtual() == []
    assert check(BridgeConfig(bodies=[Body(id="a")]), "t").virtual()[0].id == "a"


@pytest.mark.hil
def test_the_cli_reports_a_bad_config_in_one_line_exit_2(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("bodies: [{id: car1}, {id: car1}]\n")
    r = subprocess.run([sys.executable, "-m", "lab.cli", "mocap", str(path)],
                       capture_output=True, text=True, timeout=30)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert str(path) in r.stderr and "bodies[1].id" in r.stderr
    path.write_text("bodies: [{id: car1}]\n")
    r = subprocess.run([sys.executable, "-m", "lab.cli", "mocap", str(path), "--rate", "-1"],
                       capture_output=True, text=True, timeout=30)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "--rate" in r.stderr


# --- messages and wire formats ----------------------------------------------------------------


def test_messages_round_trip_and_foxglove_twins_agree():
    o = Observation("car7", 12, T0 + 5, 5 * MS, 1.0, 2.0, 0.1, *yaw_quaternion(0.5), "real")
    pose = mocap_pose(o, Header("mocap/m", 3, T0 + 6 * MS))
    assert codec.decode(codec.encode(pose), MocapPose) == pose
    assert pose.latency_ns == 5 * MS and pose.origin == "real" and pose.tracked
    fp, tf = pose_in_frame(o, "world"), frame_transform(o, "world")
    assert fp.frame_id == tf.parent_frame_id == "world" and tf.child_frame_id == "car7"
    assert (fp.timestamp.sec, fp.timestamp.nsec) == (1_700_000_000, 5)
    assert fp.pose.position == tf.translation and fp.pose.orientation == tf.rotation
    assert quaternion_yaw(*yaw_quaternion(-2.5)) == pytest.approx(-2.5)
    health = MocapHealth(
        Header("mocap/m", 0, T0), "mixed", True,
        [BodyHealth("car7", "real", "ok", 99.5, 100.0, 7.2, 10, 1, 1, 0, 0)],
        {"jump": 2}, {"bad_payload": 1}, {"restarts": 1},
    )
    assert codec.decode(codec.encode(health), MocapHealth) == health


def test_health_key_is_not_under_mocap_poses():
    k = keys.Keys("lab")
    key = k.key(keys.MOCAP_HEALTH, bridge="mocap")
    assert k.topic_of(key) is keys.MOCAP_HEALTH
    assert k.topic_of(k.key(keys.MOCAP, body="car7")) is keys.MOCAP
    assert not key.startswith(k.expr(keys.MOCAP).removesuffix("*"))


def test_reader_wire_messages_round_trip():
    frame = ReaderFrame(T0, [("Car07", 1.0, 2.0, 0.0, 0.0, 0.0, 0.0, 1.0)])
    assert decoder.decode(encode(frame)) == frame
    assert decoder.decode(encode(ReaderStatus("error", "x"))) == ReaderStatus("error", "x")


def test_truth_carried_forward_at_the_emulators_rate_stays_far_below_the_camera_noise():
    """The car emulator publishes truth at its default rate; the camera carries it forward to
    each exposure. Over a hard drive (speed and steering changing, the body's disturbances on)
    that adds far less than the camera's own 0.5 mm of noise."""
    parser = argparse.ArgumentParser()
    emulator_cli.configure(parser)
    defaults = parser.parse_args(["--car", "1"])
    dt, every = 1.0 / defaults.physics_hz, round(defaults.physics_hz / defaults.truth_hz)
    body = CarBody(BodyParams(), rng=random.Random(3))
    truth: TruthState | None = None
    errors_mm = []
    for i in range(1, round(30.0 / dt)):
        t = i * dt
        body.step(dt, 0.8 * (1 + 0.5 * math.sin(1.3 * t)), 0.4 * math.sin(2.0 * t))
        t_ns = round(t * 1e9)
        if i % every == 0:
            truth = follow_truth(truth, body.x, body.y, 0.0, body.yaw, body.v, t_ns)
        elif truth is not None:  # an exposure between two truth messages
            x, y, _, _ = predict(truth, t_ns)
            errors_mm.append(math.hypot(x - body.x, y - body.y) * 1e3)
    rms = math.sqrt(statistics.fmean(e * e for e in errors_mm))
    assert rms < 0.1 and max(errors_mm) < 0.5, (rms, max(errors_mm))
