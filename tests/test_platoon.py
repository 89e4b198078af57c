"""Platoons: the cooperative car-following law (pure), the agent that drives it on the gap it
measures and the car ahead's V2V state, string stability from measured speeds, and whole
runs on the in-process transport (`--mode sim`): CACC against ACC (no V2V)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from lab.runner import experiment
from mainframe.cav import NS
from mainframe.mapfile import load_map
from mainframe.platoon import members, string_stability
from mainframe.scenario import load_scenario
from schemas.header import Header
from schemas.vehicle import BodyState, FollowRef, MocapPose, MocapScene, V2VState
from vehicle_agent import cacc
from vehicle_agent.onboard import AgentCore

ROAD = load_map("platoon")
T0 = 1_800_000_000 * NS
H = Header("test/0", 0, T0)


def test_the_law_holds_its_gap_and_feeds_the_leaders_acceleration_forward() -> None:
    h, s0 = 0.6, 0.1
    at_gap = s0 + h * 0.3
    assert cacc.acceleration(at_gap, 0.3, 0.3, 0.0, h, s0, 0.4) == pytest.approx(0.0)
    assert cacc.acceleration(at_gap, 0.3, 0.3, -0.3, h, s0, 0.4) == pytest.approx(-0.3)
    assert cacc.acceleration(at_gap, 0.3, 0.3, None, h, s0, 0.4) == pytest.approx(0.0)  # ACC
    assert cacc.acceleration(at_gap - 0.1, 0.3, 0.3, 0.0, h, s0, 0.4) < 0.0  # too close
    # a large gap never drives it past its desired speed; a free road goes to it
    assert cacc.acceleration(2.0, 0.4, 0.4, 0.0, h, s0, 0.4) == pytest.approx(0.0)
    assert cacc.acceleration(math.inf, 0.2, 0.0, None, h, s0, 0.4) > 0.0
    assert cacc.acceleration(0.0, 0.5, 0.0, -2.0, h, s0, 0.4) == cacc.CaccGains().a_min


def _follower(v2v_age_s: float | None, a_lead: float) -> tuple[AgentCore, float]:
    """Car 2 at 0.3 m/s following car 1 at its CACC gap; car 1's V2V state says a_lead."""
    core = AgentCore(ROAD, "2")
    path = ROAD.paths["main"]
    me = path.pose(5.0)
    core.on_status(core.params.car.erpm(0.3), T0)
    core.on_pose(MocapPose(H, "car2", 1, T0, me.x, me.y, 0.0, 0.0, 0.0, 0.0, 1.0))
    gap = 0.1 + 0.6 * 0.3
    lead = path.pose(5.0 + 0.1 + gap)  # rear axle to rear axle: a body length more
    core.on_scene(MocapScene(H, [BodyState("car1", T0, lead.x, lead.y, 0.0, 0.3)]))
    core.on_reference(FollowRef(H, T0 - NS, T0 + NS, "main", "1", 0.6, 0.1, 0.4))
    if v2v_age_s is not None:
        stamp = T0 - int(v2v_age_s * NS)
        core.on_v2v(V2VState(Header("agent/1", 0, stamp), "1", "main", 5.2, 0.3, a_lead))
    core.step(T0)  # matches the pose to the path
    cmd = core.step(T0 + 20_000_000)
    return core, cmd.value


def test_the_agent_follows_on_the_leaders_v2v_state_while_it_is_fresh() -> None:
    steady, rpm_steady = _follower(0.0, 0.0)
    braking, rpm_braking = _follower(0.0, -0.4)
    assert steady.mode == braking.mode == "auto"
    assert braking.accel_cmd == pytest.approx(steady.accel_cmd - 0.4, abs=0.05)
    assert rpm_braking < rpm_steady  # the feed-forward slows it before the gap shows it
    stale, _ = _follower(0.5, -0.4)  # too old to feed forward: ACC
    assert stale.accel_cmd == pytest.approx(steady.accel_cmd, abs=0.05)
    assert steady.own_v2v()[0] == "main"


def test_an_older_v2v_state_is_counted_not_taken() -> None:
    core = AgentCore(ROAD, "2")
    core.on_v2v(V2VState(Header("agent/1", 0, T0), "1", "main", 5.0, 0.3, 0.0))
    core.on_v2v(V2VState(Header("agent/1", 0, T0 - 1), "1", "main", 4.0, 0.3, -1.0))
    core.on_v2v(V2VState(Header("agent/2", 0, T0), "2", "main", 4.0, 0.3, -1.0))  # its own
    assert core.v2v["1"].s == 5.0 and core.rejected == 1 and "2" not in core.v2v


def test_string_stability_is_each_members_dip_over_its_predecessors() -> None:
    sc = load_scenario("platoon")
    assert members(sc, "1") == ["1", "2", "3", "4", "5", "6"]
    epoch, at = 0, int(16.0 * NS)
    dips = {"1": 0.2, "2": 0.15, "3": 0.16, "4": 0.1, "5": 0.05, "6": 0.04}

    def samples(dip: float) -> list[tuple[int, float, float, float, float]]:
        out = []
        for k in range(0, 3000):
            t = k * 10_000_000
            v = 0.4 - (dip if at + 2 * NS <= t < at + 3 * NS else 0.0)
            out.append((t, 0.0, 0.0, 0.0, v))
        return out

    got = string_stability(sc, {f"car{c}": samples(d) for c, d in dips.items()}, epoch)
    assert got is not None
    assert got["dip_m_s"] == pytest.approx(list(dips.values()))
    assert got["amplification_ratio"] == pytest.approx(0.16 / 0.15)
    assert got["last_over_first"] == pytest.approx(0.2)
    # a dip no larger than twice the cruise's scatter is not a ratio's term
    noisy = {f"car{c}": samples(d) for c, d in dips.items()}
    for c in ("car5", "car6"):  # ±0.06 m/s of scatter, their dips 0.05 and 0.04 in it
        noisy[c] = [(t, x, y, yaw, v + (0.06 if (t // NS) % 2 else -0.06))
                    for t, x, y, yaw, v in noisy[c]]
    got = string_stability(sc, noisy, epoch)
    assert got is not None and got["ratios"][-1] is None and got["ratios"][-2] is None


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict]:
    return {v or "cacc": experiment(load_scenario("platoon", v), [1],
                                     Path(tmp_path_factory.mktemp(v or "cacc")), "sim", v,
                                     plots=False)
            for v in (None, "acc")}


def test_a_cacc_platoon_damps_the_leaders_dip_and_acc_does_not(runs) -> None:
    s, acc = runs["cacc"]["summary"], runs["acc"]["summary"]
    assert s["collisions"] == 0 and s["stops"] == 0 and s["completed"] == 6, s
    assert s["amplification_ratio"] < 1.0, runs["cacc"]["platoon"]
    assert all(r < 1.0 for r in runs["cacc"]["platoon"]["ratios"] if r is not None)
    assert acc["collisions"] == 0
    # without the feed-forward the dip travels back far less damped
    assert acc["amplification_ratio"] > s["amplification_ratio"]
    assert runs["acc"]["platoon"]["last_over_first"] > 2 * runs["cacc"]["platoon"][
        "last_over_first"]
