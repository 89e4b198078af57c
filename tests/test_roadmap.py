"""Road map geometry: s ↔ pose round trips, map matching, conflict points from geometry."""

from __future__ import annotations

import math
from collections import Counter

import pytest

from mainframe.conflicts import events, near_misses, relate
from mainframe.mapfile import load_map, map_names
from mainframe.roadmap import Path, Segment
from mainframe.zone import Conflict

SHIPPED = ["city", "corridor", "intersection", "lane_drop", "merge", "passing", "platoon",
           "roundabout", "speed_reduction"]


def test_every_map_is_shipped() -> None:
    assert map_names() == SHIPPED


def _probe_s(p: Path) -> list[float]:
    """Samples along a path, dense around every segment joint."""
    out = [p.length * k / 97 for k in range(97)]
    for s0 in p.starts:
        out += [s0 + d for d in (-1e-4, -1e-7, 0.0, 1e-7, 1e-4)]
    out.append(p.length - 1e-9)
    return [s for s in out if 0.0 <= s < p.length] if p.closed else \
        [min(max(s, 0.0), p.length) for s in out]


@pytest.mark.parametrize("name", SHIPPED)
def test_round_trip_s_pose_s(name: str) -> None:
    m = load_map(name)
    for p in m.paths.values():
        for s in _probe_s(p):
            q = p.pose(s)
            for hint in (s, None):
                pr = p.project(q.x, q.y, q.heading, hint=hint)
                assert abs(p.delta(s, pr.s)) <= 1e-6, (p.id, s, hint, pr)
                assert abs(pr.offset) <= 1e-9 and abs(pr.heading_error) <= 1e-9


@pytest.mark.parametrize("name", SHIPPED)
def test_lateral_offsets_project_back_near_joints(name: str) -> None:
    """A point beside the path (along its normal) maps to the same s, even at arc/line joints."""
    m = load_map(name)
    for p in m.paths.values():
        for s0 in p.starts:
            for ds in (-0.01, -1e-6, 0.0, 1e-6, 0.01):
                s = p.wrap(s0 + ds) if p.closed else min(max(s0 + ds, 0.0), p.length)
                q = p.pose(s)
                for d in (-0.08, -0.03, 0.03, 0.08):
                    x, y = q.x - d * math.sin(q.heading), q.y + d * math.cos(q.heading)
                    pr = p.project(x, y, q.heading + 0.1, hint=s)
                    assert abs(p.delta(s, pr.s)) <= 1e-9, (p.id, s, d, pr)
                    assert pr.offset == pytest.approx(d, abs=1e-9)
                    assert pr.heading_error == pytest.approx(0.1, abs=1e-9)


def test_noisy_drive_is_continuous_through_joints() -> None:
    """A car driving P1 with mocap noise, matched every 10 ms with its last s as hint."""
    p = load_map("roundabout").paths["P1"]
    s_true, s_hint = 0.0, 0.0
    k = 0
    while s_true < 2.5 * p.length:  # two and a half laps of a closed path
        q = p.pose(s_true)
        nx = 0.004 * math.sin(k * 1.7)  # deterministic "noise"
        ny = 0.004 * math.cos(k * 2.3)
        pr = p.project(q.x + nx, q.y + ny, q.heading, hint=s_hint)
        assert abs(p.delta(s_true, pr.s)) < 0.01
        assert 0.0 <= pr.s < p.length
        s_hint, s_true, k = pr.s, s_true + 0.005, k + 1


def test_hint_keeps_a_self_overlapping_path_on_its_lap() -> None:
    """An open path that circles twice passes every point twice; the hint picks the lap."""
    r = 0.5
    segs = []
    x, y, h = 0.0, -r, 0.0
    for i in range(4):
        seg = Segment(f"half{i}", x, y, h, math.pi * r, 1.0 / r)
        segs.append(seg)
        x, y, h = seg.end
    p = Path("twice", tuple(segs))
    lap = 2.0 * math.pi * r
    q = p.pose(1.0)
    assert p.project(q.x, q.y, q.heading, hint=1.0).s == pytest.approx(1.0, abs=1e-9)
    assert p.project(q.x, q.y, q.heading, hint=lap + 1.0).s == pytest.approx(lap + 1.0, abs=1e-9)
    s_hint = 0.0
    for k in range(1, 1200):  # drive both laps: s keeps growing, never falls back a lap
        s = k * 0.005
        q = p.pose(s)
        s_hint = p.project(q.x, q.y + 0.003, q.heading, hint=s_hint).s
        assert s_hint == pytest.approx(s, abs=0.005)


def test_overlapping_paths_each_keep_their_own_s() -> None:
    """P2 and P3 share (0, -0.8)-(1, -0.8); a car on either stays on its own path's s."""
    m = load_map("roundabout")
    p2, p3 = m.paths["P2"], m.paths["P3"]
    s3 = 3.0
    while s3 < 4.6:  # from before the merge to past the diverge, along P3
        q = p3.pose(s3)
        pid, pr = m.match(q.x, q.y, q.heading, path="P3", hint=s3 - 0.005)
        assert pid == "P3" and pr.s == pytest.approx(s3, abs=1e-9)
        s3 += 0.005
    q = p3.pose(3.6)  # on the shared stretch: 0.2 m past the merge on both
    assert p2.project(q.x, q.y, q.heading).s == pytest.approx(5.6, abs=1e-3)
    assert p3.project(q.x, q.y, q.heading).s == pytest.approx(3.6, abs=1e-9)


def test_window_bounds_the_answer() -> None:
    """A pose far from the hint is matched inside the window; the distance says it is off."""
    p = load_map("corridor").paths["E"]
    q = p.pose(6.0)
    pr = p.project(q.x, q.y, q.heading, hint=2.0, window=(0.5, 1.0))
    assert 1.5 <= pr.s <= 3.0
    assert pr.distance > 1.0


def test_open_path_extends_along_its_end_tangents() -> None:
    p = load_map("intersection").paths["SN"]  # starts at (0.15, -7.1) heading north
    pr = p.project(0.2, -7.4, math.pi / 2)
    assert pr.s == pytest.approx(-0.3) and pr.offset == pytest.approx(-0.05)
    end = p.pose(p.length)
    pr = p.project(end.x, end.y + 0.25, math.pi / 2)
    assert pr.s == pytest.approx(p.length + 0.25)
    assert p.pose(-0.3).y == pytest.approx(-7.4)


def test_offset_sign_is_positive_to_the_left() -> None:
    p = load_map("merge").paths["main"]  # eastbound on y = 0
    assert p.project(-1.0, 0.1).offset == pytest.approx(0.1)
    assert p.project(-1.0, -0.1).offset == pytest.approx(-0.1)
    arc = Path("cw", (Segment("a", 0.0, 0.0, 0.0, 1.0, -2.0),))  # right turn, centre (0, -0.5)
    assert arc.project(0.0, -0.1).offset == pytest.approx(-0.1)  # inside a right turn: right


# ---- conflict points -------------------------------------------------------------------------


def _find(conflicts: list[Conflict], x: float, y: float) -> Conflict:
    near = [c for c in conflicts if math.hypot(c.x - x, c.y - y) < 1e-3]
    assert len(near) == 1, (x, y, near)
    return near[0]


def test_roundabout_nodes_match_algorithm_section_7() -> None:
    zone = load_map("roundabout").zones["roundabout"]
    assert {p: (zp.entry_s, zp.length) for p, zp in zone.paths.items()} == {
        "P1": (0.0, 5.3), "P2": (0.0, 5.8), "P3": (0.0, 3.8)}
    assert len(zone.conflicts) == 3
    node1 = _find(list(zone.conflicts_of("P2")), 0.0, -0.8)
    assert node1.kind == "merge" and node1.path_j == "P3"
    assert node1.s_i == pytest.approx(5.4, abs=1e-3) and node1.s_j == pytest.approx(3.4, abs=1e-3)
    for (x, y), s1, s2 in (((-0.6245, -0.5), 2.2047, 4.6835), ((-0.6245, 0.5), 5.0245, 3.6033)):
        node = _find(list(zone.conflicts_of("P1")), x, y)
        assert node.kind == "cross" and node.path_j == "P2"
        assert node.s_i == pytest.approx(s1, abs=1e-3) and node.s_j == pytest.approx(s2, abs=1e-3)


def test_intersection_conflicts_counted_by_hand() -> None:
    """12 movements, single lanes, quarter-circle turns (left 0.75 m, right 0.45 m).

    Crossings: each straight crosses the two perpendicular straights (4 pairs); each left
    crosses the opposing straight and the straight coming from its right (8 pairs) and the
    left turns of both neighbouring approaches (4 pairs); opposing lefts pass 0.2 m apart and
    right turns cross nothing: 16. Merges: 3 movements into each of 4 exits, 3 pairs each: 12.
    Diverges: 3 movements out of each of 4 approaches: 12.
    """
    zone = load_map("intersection").zones["intersection"]
    kinds = Counter(c.kind for c in zone.conflicts)
    assert kinds == {"cross": 16, "merge": 12, "diverge": 12}
    pairs = {frozenset((c.path_i, c.path_j)): c for c in zone.conflicts}
    assert len(pairs) == 40  # every conflicting pair meets exactly once
    for c in zone.conflicts:
        if c.kind == "diverge":
            assert c.path_i[0] == c.path_j[0]  # same approach
        if c.kind == "merge":
            assert c.path_i[1] == c.path_j[1]  # same exit
    assert frozenset(("SW", "NE")) not in pairs and frozenset(("WN", "ES")) not in pairs
    assert not any("SE" in k and pairs[k].kind == "cross" for k in pairs)  # right turns
    cross_at = Counter((round(c.x, 3), round(c.y, 3)) for c in zone.conflicts
                       if c.kind == "cross")
    # four straight/straight points, and four where a straight and two lefts meet
    assert cross_at == {(sx * 0.15, sy * 0.15): 1 for sx in (-1, 1) for sy in (-1, 1)} | {
        (0.15, 0.0): 3, (-0.15, 0.0): 3, (0.0, 0.15): 3, (0.0, -0.15): 3}
    sn = zone.paths["SN"]
    assert sn.entry_s == pytest.approx(3.5)  # 3 m before the diverge at the box edge
    assert sn.stop_line == pytest.approx(sn.merging_zone[0])
    assert {zp.sign for zp in zone.paths.values()} == {"stop"}


def test_corridor_conflicts_and_zones() -> None:
    m = load_map("corridor")
    kinds = {zid: sorted((c.kind, c.path_i, c.path_j) for c in z.conflicts)
             for zid, z in m.zones.items()}
    assert kinds == {
        "roundabout": [("diverge", "E", "RN"), ("merge", "E", "RN")],
        "intersection": [("cross", "E", "IN"), ("cross", "E", "IS")],
        "merge": [("merge", "E", "M")],
    }
    for z in m.zones.values():  # 3 m of control zone before each path's first conflict point
        for pid in z.paths:
            first = min(c.s_i for c in z.conflicts_of(pid))
            assert first == pytest.approx(3.0, abs=1e-9), (z.id, pid)
    spans = sorted((z.paths["E"].entry_s, z.paths["E"].entry_s + z.paths["E"].length)
                   for z in m.zones.values())
    assert all(a[1] < b[0] for a, b in zip(spans, spans[1:], strict=False))  # in series
    signs = {(zid, p): zp.sign for zid, z in m.zones.items() for p, zp in z.paths.items()}
    assert signs == {("roundabout", "E"): "none", ("roundabout", "RN"): "yield",
                     ("intersection", "E"): "stop", ("intersection", "IS"): "stop",
                     ("intersection", "IN"): "stop", ("merge", "E"): "none",
                     ("merge", "M"): "yield"}


def test_merge_map_has_one_merge() -> None:
    z = load_map("merge").zones["merge"]
    assert [(c.kind, c.x, c.y) for c in z.conflicts] == [("merge", 0.0, 0.0)]
    ramp = z.paths["ramp"]
    assert ramp.sign == "yield" and 0.0 < ramp.stop_line < 3.0  # where the ramp is still clear


@pytest.mark.parametrize("name", SHIPPED)
def test_no_near_misses_in_shipped_maps(name: str) -> None:
    assert near_misses(load_map(name).paths) == []


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_maps_are_drivable(name: str) -> None:
    """No curve tighter than the cars' ~0.25 m minimum turning radius."""
    for seg in load_map(name).segments.values():
        assert seg.radius >= 0.3


# ---- exact intersections on hand-made geometry ----------------------------------------------


def _path(pid: str, *segs: tuple[float, float, float, float, float]) -> Path:
    return Path(pid, tuple(Segment(f"{pid}{i}", *s) for i, s in enumerate(segs)))


def test_line_arc_and_arc_arc_crossings_are_exact() -> None:
    line = _path("L", (-2.0, 0.3, 0.0, 2.0, 0.0))  # y = 0.3, eastbound to x = 0
    circle = _path("C", (0.0, -1.0, 0.0, 2.0 * math.pi, 1.0))  # unit circle round the origin
    (ev,) = [e for e in events(relate(line, circle), line, circle)]
    x = -math.sqrt(1.0 - 0.09)  # the circle, drawn from its bottom, meets y = 0.3 at x < 0
    assert (ev.kind, ev.x, ev.y) == ("cross", pytest.approx(x, abs=1e-12), pytest.approx(0.3))
    assert ev.s_a == pytest.approx(2.0 + x, abs=1e-12)
    assert ev.s_b == pytest.approx(math.pi - math.asin(0.3) + math.pi / 2, abs=1e-12)
    other = _path("D", (1.0, -1.0, 0.0, 2.0 * math.pi, 1.0))  # unit circle round (1, 0)
    xs = sorted(round(e.y, 12) for e in events(relate(circle, other), circle, other))
    assert xs == [round(-math.sqrt(0.75), 12), round(math.sqrt(0.75), 12)]


def test_merge_found_from_coincident_geometry_and_tangent_touch_absorbed() -> None:
    main = _path("main", (-2.0, 0.0, 0.0, 4.0, 0.0))  # one segment through the merge
    ramp = _path("ramp", (-1.0, -0.5, 0.0, math.pi / 2 * 0.5, 2.0),  # quarter circle ...
                 (-0.5, 0.0, math.pi / 2, 0.2, 0.0))  # ... then north: touches main only
    assert [e.kind for e in events(relate(main, ramp), main, ramp)] == ["cross"]
    on = _path("on", (-1.0, -0.5, math.pi / 2, math.pi / 2 * 0.5, -2.0),  # right quarter
               (-0.5, 0.0, 0.0, 1.0, 0.0))  # then along main: a merge, nothing else
    (ev,) = events(relate(main, on), main, on)
    assert ev.kind == "merge" and ev.s_a == pytest.approx(1.5) and ev.x == pytest.approx(-0.5)


def test_opposite_directions_on_one_lane_are_refused() -> None:
    east = _path("east", (0.0, 0.0, 0.0, 2.0, 0.0))
    west = _path("west", (1.5, 0.0, math.pi, 1.0, 0.0))
    with pytest.raises(ValueError, match="opposite directions"):
        relate(east, west)


def test_heading_picks_the_branch_where_a_path_crosses_itself() -> None:
    """A loop that crosses its own first segment: at the crossing only heading tells."""
    p = _path("loop", (-1.0, 0.0, 0.0, 2.0, 0.0),  # east to (1, 0)
              (1.0, 0.0, 0.0, 1.5 * math.pi * 0.5, 2.0),  # 270° left round (1, 0.5)
              (0.5, 0.5, -math.pi / 2, 1.0, 0.0))  # south, across the first line at x = 0.5
    second = 2.0 + 0.75 * math.pi + 0.5
    assert p.project(0.5, 0.0, 0.0).s == pytest.approx(1.5)
    assert p.project(0.5, 0.0, -math.pi / 2).s == pytest.approx(second)
    assert p.project(0.51, 0.005, -math.pi / 2 + 0.2).s == pytest.approx(second - 0.005)


def _quarters(r: float) -> list[Segment]:
    """A circle of radius r round the origin, counter-clockwise from its bottom, in quarters."""
    out, (x, y, h) = [], (0.0, -r, 0.0)
    for i in range(4):
        seg = Segment(f"q{i}", x, y, h, math.pi / 2 * r, 1.0 / r)
        out.append(seg)
        x, y, h = seg.end
    return out


def test_partly_overlapping_arcs_merge_and_diverge() -> None:
    """Arcs of one circle split differently: the shared part is found from the geometry."""
    q = _quarters(1.0)
    loop = Path("loop", tuple(q), closed=True)
    half = math.pi / 4
    start = q[0].pose_at(half)  # 45° into the first quarter
    lead = Segment("lead", start.x - math.cos(start.heading), start.y - math.sin(start.heading),
                   start.heading, 1.0, 0.0)
    arc = Segment("arc", start.x, start.y, start.heading, math.pi / 2, 1.0)  # 45° to 135°
    end = arc.end
    leave = Segment("leave", end.x, end.y, end.heading, 1.0, 0.0)
    b = Path("b", (lead, arc, leave))
    kinds = [(e.kind, round(e.s_a, 9), round(e.s_b, 9)) for e in events(relate(loop, b), loop, b)]
    assert kinds == [("merge", round(half, 9), 1.0), ("diverge", round(3 * half, 9),
                                                      round(1.0 + math.pi / 2, 9))]


def test_shared_stretch_across_a_closed_paths_origin_is_one_stretch() -> None:
    q = _quarters(1.0)
    loop = Path("loop", tuple(q), closed=True)
    s3 = q[3].pose_at(0.0)
    lead = Segment("lead", s3.x - math.cos(s3.heading), s3.y - math.sin(s3.heading),
                   s3.heading, 1.0, 0.0)
    e0 = q[0].end
    leave = Segment("leave", e0.x, e0.y, e0.heading, 1.0, 0.0)
    b = Path("b", (lead, q[3], q[0], leave))
    rel = relate(loop, b)
    assert len(rel.shared) == 1 and rel.meetings == ()
    (sh,) = rel.shared
    assert sh.s_a == pytest.approx(1.5 * math.pi) and sh.length == pytest.approx(math.pi)
    assert sh.merge and sh.diverge


def test_arcs_of_one_circle_driven_both_ways_are_refused() -> None:
    q = _quarters(1.0)
    back = q[1].end
    reverse = Segment("rev", back.x, back.y, back.heading + math.pi, math.pi / 2, -1.0)
    with pytest.raises(ValueError, match="opposite directions"):
        relate(Path("a", (q[1],)), Path("b", (reverse,)))
