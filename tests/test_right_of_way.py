"""The scripted human's give-way decisions at the roundabout's conflict points."""

from __future__ import annotations

from driver_station.human import Seen
from driver_station.right_of_way import FRONT, HOLD_BACK_M, RightOfWay
from mainframe.scenario import load_scenario

ROAD = load_scenario("mixed").road
ZONE = ROAD.zones["roundabout"]


def _at(path: str, zone_s: float, v: float, car: str) -> Seen:
    """A car with its front bumper `zone_s` into the zone on `path`, at speed v."""
    p = ROAD.paths[path]
    pose = p.pose(p.wrap(ZONE.paths[path].entry_s + zone_s - FRONT))
    return Seen(car, pose.x, pose.y, pose.heading, v)


def _front(path: str, zone_s: float) -> float:
    return ZONE.paths[path].entry_s + zone_s


def _n3(path: str) -> float:
    return next(c.s_i for c in ZONE.conflicts_of(path) if c.node == "n3")


def test_a_driver_on_the_yield_path_gives_way_to_a_human_coming_on_the_priority_path():
    me = RightOfWay(ROAD, "P3", gap_s=2.0, among=frozenset({"2"}))  # P3 yields to P2 at n3
    at = _n3("P3") - 1.0
    other = _at("P2", _n3("P2") - 1.2, 0.4, "2")  # 3 s away: within my 2.5 s + 2 s
    hold = me.hold("4", _front("P3", at), 0.4, [other])
    assert hold is not None and 0.0 < hold < 1.0 - HOLD_BACK_M + 1e-9
    far = _at("P2", _n3("P2") - 2.4, 0.4, "2")  # 6 s away: the gap is accepted
    assert me.hold("4", _front("P3", at), 0.4, [far]) is None


def test_a_cav_is_not_given_way_to_unless_it_is_in_the_point():
    me = RightOfWay(ROAD, "P3", gap_s=2.0, among=frozenset({"8"}))
    at = _n3("P3") - 1.0
    coming = _at("P2", _n3("P2") - 1.2, 0.4, "1")  # car 1 is a CAV
    assert me.hold("4", _front("P3", at), 0.4, [coming]) is None
    inside = _at("P2", _n3("P2") + 0.05, 0.0, "1")  # standing in the point
    assert me.hold("4", _front("P3", at), 0.4, [inside]) is not None


def test_on_the_priority_path_the_first_to_arrive_goes():
    me = RightOfWay(ROAD, "P2", gap_s=2.0, among=frozenset({"4"}))
    at = _n3("P2") - 1.0  # 2.5 s away at 0.4
    sooner = _at("P3", _n3("P3") - 0.4, 0.4, "4")  # 1 s away
    later = _at("P3", _n3("P3") - 1.6, 0.4, "4")  # 4 s away
    assert me.hold("2", _front("P2", at), 0.4, [sooner]) is not None
    assert me.hold("2", _front("P2", at), 0.4, [later]) is None


def test_too_late_to_stop_it_goes_on():
    me = RightOfWay(ROAD, "P3", gap_s=2.0, among=frozenset({"2"}))
    (point,) = me.points  # n3, held short of where the paths come close (a shallow merge)
    assert point.hold < _front("P3", _n3("P3")) - HOLD_BACK_M
    front = point.hold - 0.1  # 0.1 m before its hold point; from 0.5 m/s it needs 0.28 m
    other = _at("P2", _n3("P2") - 0.5, 0.4, "2")
    assert me.hold("4", front, 0.5, [other]) is None
    assert me.hold("4", front, 0.1, [other]) is not None  # slow: it stops


def test_a_human_standing_short_of_the_point_is_not_waited_for():
    me = RightOfWay(ROAD, "P3", gap_s=2.0, among=frozenset({"2"}))
    at = _n3("P3") - 1.0
    standing = _at("P2", _n3("P2") - 0.6, 0.0, "2")  # queued behind a CAV, say
    assert me.hold("4", _front("P3", at), 0.4, [standing]) is None
