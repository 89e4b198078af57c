"""Traffic figures over every vehicle's passes (mainframe/traffic.py), on drawn motions."""

from __future__ import annotations

import pytest

from mainframe.scenario import load_scenario
from mainframe.traffic import NS, passes, traffic
from vehicle_agent.bodies import FRONT_OFFSET


def _drive(path, s_from: float, speed: float, t_from: float, t_to: float,
           stop: tuple[float, float] | None = None) -> list:
    """Rear-axle samples at 50 Hz along `path` at `speed`, standing still over `stop` (s)."""
    out, s, t = [], s_from, t_from
    while t <= t_to:
        v = 0.0 if stop and stop[0] <= t < stop[1] else speed
        p = path.pose(path.wrap(s))
        out.append((round(t * NS), p.x, p.y, p.heading, v))
        s += v * 0.02
        t += 0.02
    return out


def test_every_vehicle_counts_humans_too_and_a_stop_shows():
    sc = load_scenario("mixed", "two_humans")
    zone = sc.road.zones["roundabout"]
    bodies = {}
    for v in sc.spec.vehicles:
        path = sc.road.paths[v.path]
        start = zone.paths[v.path].entry_s - FRONT_OFFSET - 0.5  # 0.5 m before the entry
        stop = (4.0, 6.0) if v.id == "4" else None  # the human on P3 stops inside for 2 s
        bodies[f"car{v.id}"] = _drive(path, start, 0.25, 0.0, 40.0, stop)
    got = passes(sc, bodies)
    assert sorted(p.vehicle for p in got) == sorted(v.id for v in sc.spec.vehicles)
    for p in got:
        length = zone.paths[next(v.path for v in sc.spec.vehicles if v.id == p.vehicle)].length
        extra = 2.0 if p.vehicle == "4" else 0.0
        assert p.travel_s == pytest.approx(length / 0.25 + extra, abs=0.05)
        assert p.stops == (1 if p.vehicle == "4" else 0)
        assert p.human == (p.vehicle in ("4", "8"))
    summary, zones = traffic(sc, bodies, 0)
    assert summary["stops_all"] == 1
    last_exit = max(p.t_out for p in got) / NS / 60.0
    assert summary["throughput_per_min"] == pytest.approx(len(got) / last_exit)
    assert zones[0]["zone"] == "roundabout" and zones[0]["passes"] == len(got)
    assert summary["mean_delay_s"] > 0.0  # slower than vmax


def test_a_car_that_never_leaves_the_zone_has_no_pass():
    sc = load_scenario("mixed", "two_humans")
    path = sc.road.paths["P2"]
    entry = sc.road.zones["roundabout"].paths["P2"].entry_s
    bodies = {"car1": _drive(path, entry - FRONT_OFFSET - 0.5, 0.25, 0.0, 5.0)}
    assert passes(sc, bodies) == []
    assert traffic(sc, bodies, 0)[0]["throughput_per_min"] is None


def test_a_car_that_laps_for_ever_is_scored_in_one_pass_over_its_samples():
    """A soak's cars have a million passes: counting stops where its samples do (it once
    scanned them again for every pass not made)."""
    import msgspec

    sc = load_scenario("mixed", "two_humans")
    lapping = [msgspec.structs.replace(v, passes=1_000_000) for v in sc.spec.vehicles]
    sc = msgspec.structs.replace(sc, spec=msgspec.structs.replace(sc.spec, vehicles=lapping))
    path = sc.road.paths["P2"]
    entry = sc.road.zones["roundabout"].paths["P2"].entry_s
    bodies = {"car1": _drive(path, entry - FRONT_OFFSET - 0.5, 0.5, 0.0, 60.0)}
    assert len(passes(sc, bodies)) == 3  # 30 m of P2 (11.6 m a lap): its zone 3 times
