"""The road graph from geometry and the cheapest routes through it, against brute force."""

from __future__ import annotations

import math

import pytest

from helpers import minicity
from mainframe.mapfile import load_map, map_names
from mainframe.routing import as_path, cost, route, successors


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
def test_route_prints_the_route_and_refuses_in_one_line() -> None:
    ok = minicity("route", "corridor", "--from", "rn_approach", "--to", "e_merge_out",
                  timeout=60)
    assert ok.returncode == 0, ok.stderr
    assert "8 segments, 20.163 m" in ok.stdout
    bad = minicity("route", "corridor", "--from", "is_in", "--to", "e_merge_out", timeout=60)
    assert bad.returncode == 2 and bad.stdout == ""
    assert bad.stderr == ("minicity route: error: --to: no route from 'is_in' leads to "
                          "'e_merge_out' in map corridor\n")
