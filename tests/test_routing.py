"""The road graph from geometry and the cheapest routes through it, against brute force."""

from __future__ import annotations

import math
import random

import pytest

from helpers import minicity
from mainframe.mapfile import load_map, map_names
from mainframe.routing import as_path, cost, predict, route, successors, zone_segments


def _brute(succ: dict[str, list[str]], costs: dict[str, float], a: str, b: str) -> float:
    """The cheapest simple path from a to b by enumerating them all (the maps are small)."""
    best = math.inf

    def walk(sid: str, seen: set[str], c: float) -> None:
        nonlocal best
        if c >= best:
            return
        if sid == b:
            best = c
            return
        for n in succ[sid]:
            if n not in seen:
                walk(n, seen | {n}, c + costs[n])

    walk(a, {a}, costs[a])
    return best


# every simple path between every pair: fine for a bottleneck's map, not for the city's 124
# segments (its graph has too many; its routes are checked on its loops in test_city)
SMALL_MAPS = [m for m in map_names() if m != "city"]


@pytest.mark.parametrize("name", SMALL_MAPS)
@pytest.mark.parametrize("objective", ["time", "length"])
def test_every_route_is_as_cheap_as_the_brute_forces_best(name, objective) -> None:
    road = load_map(name)
    succ = successors(road.segments)
    costs = {s: cost(seg, objective, 0.5) for s, seg in road.segments.items()}
    for a in road.segments:
        for b in road.segments:
            want = _brute(succ, costs, a, b)
            got = route(road, a, b, objective)
            if want == math.inf:
                assert got is None, (a, b)
                continue
            assert got is not None, (a, b)
            assert sum(costs[s] for s in got.segments) == pytest.approx(want), (a, b)
            assert got.segments[0] == a and got.segments[-1] == b
            as_path(road, got, "r")  # its joints hold like a declared path's


def _brute_predicted(road, succ, a: str, b: str, objective: str, delays: dict[str, float]
                     ) -> tuple[float, float]:
    """The least (objective, tie-break) over every simple route from a to b, each predicted
    whole by `predict` (independently of how `route` adds its costs up)."""
    zones_of = zone_segments(road)
    best = (math.inf, math.inf)

    def key(segs: tuple[str, ...]) -> tuple[float, float]:
        p = predict(road, segs, 0.5, delays, zones_of)
        return (p.time_s, p.energy) if objective == "time" else (p.energy, p.time_s)

    def walk(segs: tuple[str, ...]) -> None:
        nonlocal best
        k = key(segs)
        if k >= best:
            return
        if segs[-1] == b:
            best = k
            return
        for n in succ[segs[-1]]:
            if n not in segs:
                walk((*segs, n))

    walk((a,))
    return best


@pytest.mark.parametrize("name", SMALL_MAPS)
@pytest.mark.parametrize("objective", ["time", "energy"])
def test_predicted_time_and_energy_routes_are_the_brute_forces_best(name, objective) -> None:
    """With each zone's delay drawn at random (seeded), the fastest and the eco route are
    the best of every simple route, predicted whole."""
    road = load_map(name)
    succ = successors(road.segments)
    rng = random.Random(7)
    for trial in range(3):
        delays = {z: rng.choice([0.0, rng.uniform(0.0, 6.0)]) for z in road.zones}
        for a in road.segments:
            for b in rng.sample(sorted(road.segments), min(6, len(road.segments))):
                want = _brute_predicted(road, succ, a, b, objective, delays)
                got = route(road, a, b, objective, delays=delays)
                if want[0] == math.inf:
                    assert got is None, (a, b)
                    continue
                assert got is not None, (a, b)
                p = got.predicted
                have = (p.time_s, p.energy) if objective == "time" else (p.energy, p.time_s)
                assert have == pytest.approx(want, rel=1e-9, abs=1e-12), (trial, a, b)


def test_a_zone_delay_costs_time_and_the_energy_of_absorbing_it() -> None:
    """The speed-reduction map: slowing to the school's 0.25 m/s costs energy on the way in
    and out; a delay at its zone adds its time and 6 v² d² / T³."""
    road = load_map("speed_reduction")
    free = route(road, "approach", "away", "energy")
    assert free is not None and free.predicted.zones == ("school",)
    # 0.5 → 0.25 on the 9.5 m approach, 0.25 → 0.5 on the 3 m away
    change = 0.25 ** 2 * 0.75 / (4 * 9.5) + 0.25 ** 2 * 0.75 / (4 * 3.0)
    assert free.predicted.energy == pytest.approx(change)
    late = route(road, "approach", "away", "energy", delays={"school": 2.0})
    assert late is not None
    assert late.predicted.time_s == pytest.approx(free.predicted.time_s + 2.0)
    assert late.predicted.energy > free.predicted.energy


def test_connectivity_is_where_a_segment_ends_and_another_starts() -> None:
    road = load_map("corridor")
    succ = successors(road.segments)
    assert succ["ring_b"] == ["e_exit", "ring_c"]  # a fork: leave or go round
    assert succ["e_link2"] == ["e_merge_out"] and succ["m_merge"] == ["e_merge_out"]
    assert succ["e_merge_out"] == []  # the map's edge: the end of paths E and M
    # a route no declared path drives: in from the north, out along the ego path
    r = route(road, "rn_approach", "e_merge_out")
    assert r is not None and "ring_b" in r.segments and "e_exit" in r.segments


def test_a_limited_segment_costs_its_time_at_the_limit() -> None:
    road = load_map("speed_reduction")
    r = route(road, "approach", "away")
    assert r is not None
    assert r.free_time_s == pytest.approx(9.5 / 0.5 + 2.0 / 0.25 + 3.0 / 0.5)


@pytest.mark.hil
def test_route_prints_the_route_and_refuses_in_one_line(tmp_path) -> None:
    ok = minicity("route", "corridor", "--from", "rn_approach", "--to", "e_merge_out",
                  timeout=60)
    assert ok.returncode == 0, ok.stderr
    assert "8 segments, 20.163 m" in ok.stdout
    assert "zones roundabout intersection merge" in ok.stdout
    results = tmp_path / "results.json"
    results.write_text('{"zones": [{"zone": "merge", "mean_delay_s": 2.0}]}')
    eco = minicity("route", "corridor", "--from", "rn_approach", "--to", "e_merge_out",
                   "--objective", "energy", "--delays", str(results), timeout=60)
    assert eco.returncode == 0, eco.stderr
    assert "predicted: 42.33 s" in eco.stdout  # 40.33 s at free flow, 2 s at the merge
    results.write_text('{"zones": [{"zone": "merge", "mean_delay_s": "soon"}]}')
    garbled = minicity("route", "corridor", "--from", "rn_approach", "--to", "e_merge_out",
                       "--delays", str(results), timeout=60)
    assert garbled.returncode == 2 and garbled.stdout == ""
    assert garbled.stderr.startswith(f"minicity route: error: {results}: zones: not a run's")
    assert garbled.stderr.count("\n") == 1
    bad = minicity("route", "corridor", "--from", "is_in", "--to", "e_merge_out", timeout=60)
    assert bad.returncode == 2 and bad.stdout == ""
    assert bad.stderr == ("minicity route: error: --to: no route from 'is_in' leads to "
                          "'e_merge_out' in map corridor\n")
