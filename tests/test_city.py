"""The city: routes that meet in many places, each meeting its own zone (`at`, `within`), two
routes entering a zone already in one lane, cars that start anywhere on a loop and lap on
after their route is done, and the city scenario itself in sim (its `small` variant)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from lab.runner import experiment
from mainframe.cav import CavCore, CavParams
from mainframe.idm import IdmParams
from mainframe.mapfile import decode_map, load_map
from mainframe.scenario import load_scenario
from mainframe.world import World
from minicity.errors import InputError

KINDS = {"roundabout", "intersection", "junction", "merge", "lane_drop", "lane_change",
         "passing", "speed_reduction"}

CITY = (Path(__file__).parent.parent / "mainframe" / "maps" / "city.yaml").read_text()


def test_every_meeting_of_two_routes_is_its_own_zone_by_where_it_is() -> None:
    """The ring road `o` and block route b01 meet at two junctions 1.6 m apart: with `at`
    each junction's zone takes the conflicts near its point only."""
    road = decode_map(CITY, "city.yaml")
    west, east = road.zones["t_sw"], road.zones["t_se"]
    for z, side in ((west, -1.0), (east, 1.0)):
        assert {"o", "b01"} <= set(z.paths) and z.paths["o"].length < 1.5
        assert all(c.x * side > -0.05 for c in z.conflicts), [(c.kind, c.x) for c in z.conflicts]
    o_w, o_e = west.paths["o"], east.paths["o"]
    assert o_w.entry_s + o_w.length < o_e.entry_s


def test_without_at_a_zone_reaches_over_every_meeting_of_its_routes() -> None:
    """The same junction without `at`: it stretches from the first meeting of its routes to
    the last, over the other zones on them — refused, naming the field."""
    text = CITY.replace("    at: [-0.8, -1.6]\n    within: 0.5\n", "", 1)
    assert text != CITY
    with pytest.raises(InputError) as exc:
        decode_map(text, "city.yaml")
    assert exc.value.field.startswith("zones.")


def test_a_zone_needs_a_positive_reach() -> None:
    text = CITY.replace("within: 0.5", "within: 0", 1)
    with pytest.raises(InputError) as exc:
        decode_map(text, "city.yaml")
    assert exc.value.field.endswith(".within") and "positive" in exc.value.reason


def test_two_routes_already_in_one_lane_meet_where_the_later_enters() -> None:
    """The beltway's school zone: three routes that joined before it share its lane, and no
    conflict of theirs lies inside. Each pair gets a merge at the entry, so the coordinator
    orders them and keeps their rear-end gap."""
    school = load_map("city").zones["school"]
    pairs = {frozenset((c.path_i, c.path_j)) for c in school.conflicts if c.kind == "merge"}
    assert pairs == {frozenset(p) for p in (("belt", "belt_passing"), ("belt", "belt_inner"),
                                            ("belt_passing", "belt_inner"))}
    assert all(abs(c.s_i) < 1e-6 and abs(c.s_j) < 1e-6 for c in school.conflicts)


def test_the_city_has_the_labs_bottlenecks_on_its_floor() -> None:
    road = load_map("city")
    assert len(road.zones) >= 12
    assert {z.kind for z in road.zones.values()} == KINDS - {"merge"}
    xs = [p.pose(s)[0] for p in road.paths.values() for s in _samples(p.length)]
    ys = [p.pose(s)[1] for p in road.paths.values() for s in _samples(p.length)]
    assert max(xs) - min(xs) <= 6.5 and max(ys) - min(ys) <= 6.1  # the lab's 6.1 m floor
    assert all(p.closed for p in road.paths.values())  # every route a loop
    from mainframe.conflicts import near_misses, unzoned
    assert near_misses(road.paths) == [] and unzoned(road.paths, road.zones) == []


def test_a_map_is_decoded_once_per_content() -> None:
    assert load_map("city") is load_map("city")


def test_a_car_starting_mid_loop_heads_for_the_next_zone_ahead() -> None:
    road = load_map("city")
    path = road.paths["b01"]
    zones = sorted((zp.entry_s, z.id) for z in road.zones.values()
                   if (zp := z.paths.get("b01")))
    (e0, _), (e1, second) = zones[0], zones[1]
    cav = CavCore("1", "b01", road, IdmParams(), CavParams(), epoch_ns=0, start_ns=0,
                  release_ns=10**9, entry_speed=0.3, stage_s=e0 + 0.5 * (e1 - e0),
                  s=e0 + 0.5 * (e1 - e0))
    assert path.closed and cav._next_zone().zone == second  # noqa: SLF001


def test_a_looping_car_laps_on_coordinated_after_its_route() -> None:
    sc = load_scenario("city", "small")
    world = World(sc, 0)
    assert all(c.params.lap_on for c in world.cavs.values())
    for v in sc.spec.vehicles:  # each waits where its scenario puts it, outside its zones
        cav = world.cavs[v.id]
        assert cav.stage_s == v.start_s
        for z in sc.road.zones.values():
            zp = z.paths.get(v.path)
            if zp is not None:
                into = (cav.stage_s + cav.params.front_offset - zp.entry_s) % cav.path.length
                assert into > zp.length, (v.id, z.id)


@pytest.fixture(scope="module")
def small(tmp_path_factory) -> dict:
    out = tmp_path_factory.mktemp("city-small")
    experiment(load_scenario("city", "small"), [1], out, "sim", "small", plots=False)
    return json.loads((out / "results.json").read_text())


def test_the_small_city_in_sim_completes_every_route_without_a_stop_in_a_zone(small) -> None:
    s = small["summary"]
    assert s["collisions"] == 0 and s["completed"] == len(small["vehicles"]) == 10
    assert all(z["stops"] == 0 for z in small["zones"]), small["zones"]
    assert {z["zone"] for z in small["zones"] if z["passes"]} >= {
        "x_west", "x_east", "rb_west", "rb_east", "passing", "school", "lane_drop"}
    assert s["limit_excess_max"] <= 0.03  # past the zone IDM drives at the limit, ± its ripple
    assert s["throughput_per_min"] > 0 and s["mean_travel_time_s"] > 0


def _samples(length: float) -> list[float]:
    return [length * k / 200 for k in range(200)]


def test_the_city_scenarios_load(tmp_path: Path) -> None:
    for variant in (None, "small", "baseline"):
        sc = load_scenario("city", variant)
        assert sc.road.name == "city"
        assert len(sc.spec.vehicles) == (10 if variant == "small" else 50)


def test_a_route_across_the_city_is_no_longer_than_its_loop_between_the_two() -> None:
    """Along the ring road from its first segment to its last: the road graph finds the
    loop's own way or a shorter one (the brute-force check is for the small maps)."""
    from mainframe.routing import route
    road = load_map("city")
    o = road.paths["o"]
    r = route(road, o.segments[0].id, o.segments[-1].id, "length")
    assert r is not None and r.segments[0] == o.segments[0].id
    assert r.length <= o.length + 1e-9
