"""Scenario files: the shipped ones load, and every mistake is one line naming the field."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from mainframe.conflicts import unzoned
from mainframe.mapfile import load_map
from mainframe.scenario import SCENARIO_DIR, load_scenario
from mainframe.world import World
from minicity.errors import InputError

CROSSING_MAP = """
name: crossing
segments:
  a: {start: [-2, 0, 0], length: 4}
  b: {start: [0, -2, 90], length: 4}
paths:
  A: {segments: [a]}
  B: {segments: [b]}
zones:
  z:
    paths:
      A: {entry: 0.5, length: 1.0}
      B: {entry: 0.5, length: 1.0}
"""


@pytest.mark.parametrize("name", sorted(p.stem for p in SCENARIO_DIR.glob("*.yaml")))
def test_shipped_scenarios_load_and_stage(name):
    sc = load_scenario(name)
    world = World(sc, 0)
    assert len(world.cavs) == len(sc.spec.vehicles)
    for variant in sc.spec.variants:
        assert load_scenario(name, variant).spec.controller in ("optimal", "baseline")


def test_shipped_maps_have_no_conflict_outside_a_zone():
    for name in ("roundabout", "intersection", "merge", "corridor"):
        road = load_map(name)
        assert unzoned(road.paths, road.zones) == [], name


def test_a_crossing_outside_every_zone_is_refused(tmp_path):
    m = tmp_path / "crossing.yaml"
    m.write_text(CROSSING_MAP)  # the zone ends before the paths cross at (0, 0)
    road = load_map(str(m))
    (u,) = unzoned(road.paths, road.zones)
    assert u.kind == "cross" and abs(u.x) < 1e-9 and abs(u.y) < 1e-9
    sc = tmp_path / "s.yaml"
    sc.write_text(f"map: {m}\nvehicles:\n  - {{id: '1', path: A, release_s: 2}}\n"
                  "  - {id: '2', path: B, release_s: 2}\n")
    with pytest.raises(InputError, match="outside every control zone"):
        load_scenario(str(sc))


@pytest.mark.parametrize("body, field", [
    ("map: merge\nvehicles: [{id: '1', path: nowhere}]\n", "vehicles[0].path"),
    ("map: merge\nvehicles: [{id: '1', path: main, entry_speed: 2.0}]\n",
     "vehicles[0].entry_speed"),
    ("map: merge\nvehicles: [{id: '1', path: main}, {id: '1', path: ramp}]\n", "vehicles[1].id"),
    ("map: merge\nvehicles: [{id: '1', path: main, release: 3}]\n", "vehicles[0]"),
    ("map: merge\nduration_s: soon\nvehicles: []\n", "duration_s"),
    ("map: merge\ncontroller: magic\nvehicles: []\n", "controller"),
    ("map: merge\nvehicles: [{id: '1', path: main, vmax: 0.9}]\n", "vehicles[0].vmax"),
    ("map: merge\nvehicles: [{id: '1', path: main, vmax: 0.2, entry_speed: 0.3}]\n",
     "vehicles[0].entry_speed"),
    ("map: merge\nvehicles: [{id: '1', path: main, follow: {leader: '9'}}]\n",
     "vehicles[0].follow.leader"),
    ("map: merge\nvehicles: [{id: '1', path: main}, {id: '2', path: ramp, follow: {leader: '1',"
     " headway_s: 0}}]\n", "vehicles[1].follow"),
    ("map: merge\nvehicles: [{id: '1', path: main, disturbance: {at_s: 1, for_s: 0, "
     "speed: 0.2}}]\n", "vehicles[0].disturbance"),
])
@pytest.mark.hil
def test_malformed_scenarios_are_one_line_with_exit_code_2(tmp_path, body, field):
    path = tmp_path / "bad.yaml"
    path.write_text(body)
    r = subprocess.run([sys.executable, "-m", "lab.cli", "run", str(path), "--out",
                        str(tmp_path / "out"), "--mode", "sim"], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0] and field in lines[0], lines
    assert not (Path(tmp_path) / "out" / "results.json").exists()
