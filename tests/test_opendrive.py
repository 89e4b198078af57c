"""`minicity map export MAP --format opendrive`: read back, every road lies on its segment
(OpenDRIVE's own line and arc formulas, evaluated here), its lane centred on it, and every
path's succession is there, directly or through a junction."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import pytest

from lab.cli import main
from mainframe.mapfile import load_map
from mainframe.opendrive import LANE_WIDTH


def _reference(geometry: ET.Element, t: float) -> tuple[float, float, float]:
    """A plan-view geometry's point and heading at t, as the OpenDRIVE standard defines them."""
    x, y, hdg = (float(geometry.get(k)) for k in ("x", "y", "hdg"))
    arc = geometry.find("arc")
    if arc is None:
        assert geometry.find("line") is not None
        return x + t * math.cos(hdg), y + t * math.sin(hdg), hdg
    k = float(arc.get("curvature"))
    return (x + (math.sin(hdg + k * t) - math.sin(hdg)) / k,
            y - (math.cos(hdg + k * t) - math.cos(hdg)) / k, hdg + k * t)


@pytest.mark.parametrize("name", ["roundabout", "intersection", "merge", "corridor",
                                  "speed_reduction", "passing"])
def test_every_road_is_its_segment_and_every_path_is_linked(tmp_path, capsys, name):
    out = tmp_path / f"{name}.xodr"
    assert main(["map", "export", name, "--format", "opendrive", "--out", str(out)]) == 0
    root = ET.parse(out).getroot()
    header = root.find("header")
    assert (header.get("revMajor"), header.get("revMinor"), header.get("name")) == ("1", "7",
                                                                                    name)
    road_map = load_map(name)
    roads = {r.get("name"): r for r in root.iter("road")}
    assert set(roads) == set(road_map.segments)
    for sid, seg in road_map.segments.items():
        road = roads[sid]
        assert float(road.get("length")) == pytest.approx(seg.length, abs=1e-9)
        (geometry,) = road.find("planView")
        offset = float(road.find("lanes/laneOffset").get("a"))
        width = float(road.find("lanes/laneSection/right/lane/width").get("a"))
        assert offset == pytest.approx(width / 2) and width == LANE_WIDTH  # lane centred
        for k in range(11):
            t = seg.length * k / 10
            x, y, hdg = _reference(geometry, t)
            want = seg.pose_at(t)
            assert math.hypot(x - want.x, y - want.y) < 1e-3, (sid, t)
            assert abs(math.remainder(hdg - want.heading, math.tau)) < 1e-6
        speed = road.find("lanes/laneSection/right/lane/speed")  # a lower limit: its record
        assert (None if speed is None else float(speed.get("max"))) == seg.speed_limit
    by_id = {r.get("id"): r.get("name") for r in root.iter("road")}
    junctions = {j.get("id"): {(by_id[c.get("incomingRoad")], by_id[c.get("linkedRoad")])
                               for c in j.iter("connection")} for j in root.iter("junction")}
    for path in road_map.paths.values():
        ids = [s.id for s in path.segments]
        pairs = list(zip(ids, ids[1:], strict=False)) + ([(ids[-1], ids[0])] if path.closed
                                                          else [])
        for a, b in pairs:
            succ = roads[a].find("link/successor")
            pred = roads[b].find("link/predecessor")
            assert succ is not None and pred is not None, (a, b)
            for end, other in ((succ, b), (pred, a)):
                if end.get("elementType") == "road":
                    assert by_id[end.get("elementId")] == other, (a, b)
                else:
                    assert (a, b) in junctions[end.get("elementId")], (a, b)
    assert "wrote" in capsys.readouterr().out


def test_an_unknown_format_is_one_line_and_exit_2(tmp_path, capsys):
    assert main(["map", "export", "roundabout", "--format", "lanelet2", "--out",
                 str(tmp_path / "m.osm")]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert "--format" in line
