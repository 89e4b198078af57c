"""Map files: every mistake is one line naming the file, the field and the reason (exit 2)."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from helpers import minicity
from mainframe.mapfile import check_speed_limits, decode_map, load_map, map_file
from minicity.errors import InputError

# P1: east along y = 0, then a left quarter circle; P2: north along x = 1, crossing P1 at (1, 0)
GOOD = """\
segments:
  a:  {start: [0, 0, 0], length: 2.0}
  b:  {after: a, radius: 0.5, angle: 90}
  c:  {start: [1, -1, 90], length: 2.0}
paths:
  P1: {segments: [a, b]}
  P2: {segments: [c]}
zones:
  z:
    paths:
      P1: {entry: 0.0, length: 2.5, priority: true}
      P2: {entry: 0.0, length: 2.0, sign: yield}
"""


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return minicity("map", *args, timeout=60)


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    return path


@pytest.mark.hil
def test_good_file_checks(tmp_path: Path) -> None:
    res = _run("check", str(_write(tmp_path, GOOD)))
    assert res.returncode == 0, res.stderr
    assert "n1   cross    P1 s=1.0000  P2 s=1.0000  at (1.0000, 0.0000)" in res.stdout


@pytest.mark.parametrize(("old", "new", "field", "reason"), [
    ("b:  {after: a,", "b:  {start: [2.002, 0, 0],", "paths.P1.segments[1]",
     "'b' starts 2.0 mm from the end of 'a' (limit 1 mm)"),
    ("[a, b]", "[a, nope]", "paths.P1.segments[1]", "unknown segment 'nope'"),
    ("P2: {entry: 0.0,", "P2: {entry: 2.5,", "zones.z.paths.P2.entry",
     "2.500 m is beyond the path's length 2.000 m"),
    ("length: 2.0}\n  b:", "length: two}\n  b:", "segments.a.length",
     "expected float | null, got str"),
])
@pytest.mark.hil
def test_bad_file_is_one_line_and_exit_2(tmp_path: Path, old: str, new: str, field: str,
                                         reason: str) -> None:
    assert old in GOOD
    path = _write(tmp_path, GOOD.replace(old, new))
    res = _run("check", str(path))
    assert res.returncode == 2
    assert res.stdout == ""
    assert res.stderr.count("\n") == 1
    assert res.stderr == f"minicity map: error: {path}: {field}: {reason}\n"


def _error(text: str) -> InputError:
    with pytest.raises(InputError) as info:
        decode_map(text, "m.yaml")
    assert info.value.source == "m.yaml"
    assert "\n" not in str(info.value)
    return info.value


@pytest.mark.parametrize(("old", "new", "field", "reason"), [
    ("paths:\n  P1", "paths: [\n  P1", "line 7, column 3", "YAML syntax"),
    ("length: 2.0}\n  b:", "lenght: 2.0}\n  b:", "segments.a", "unknown field lenght"),
    ("[0, 0, 0]", "[0, 0]", "segments.a.start", "expected array of length 3, got 2"),
    ("{after: a, radius", "{after: b, radius", "segments.b", "goes round in a circle"),
    ("{after: a, radius", "{start: [2, 0, 0], after: a, radius", "segments.b",
     "give exactly one of start, after, before"),
    ("{after: a, radius", "{after: zz, radius", "segments.b.after", "unknown segment 'zz'"),
    ("radius: 0.5, angle: 90", "radius: 0.5, angle: 400", "segments.b", "at most 360°"),
    ("radius: 0.5, angle: 90", "radius: 0.5, length: 1.0", "segments.b",
     "give length (and curvature), or radius and angle"),
    ("length: 2.0}\n  b:", "length: -2.0}\n  b:", "segments.a.length", "must be positive"),
    ("P1: {segments: [a, b]}", "P1: {segments: [a, b], closed: true}", "paths.P1.closed",
     "the path's start is"),
    ("P1: {segments: [a, b]}", "P1: {segments: []}", "paths.P1.segments", "at least one"),
    ("P2: {entry: 0.0,", "P9: {entry: 0.0,", "zones.z.paths.P9", "unknown path 'P9'"),
    ("P2: {entry: 0.0,", "P2: {entry: 0.0, entry_before_conflict: 1.0,",
     "zones.z.paths.P2.entry_before_conflict", "give exactly one of entry"),
    ("P2: {entry: 0.0, length: 2.0,", "P2: {entry: 0.0,", "zones.z.paths.P2.exit_after_conflict",
     "give exactly one of exit, length, exit_after_conflict"),
    ("length: 2.5, priority", "length: 3.0, priority", "zones.z.paths.P1.length",
     "the zone ends 3.000 m along a path 2.785 m long"),
    ("P2: {entry: 0.0,", "P2: {entry_before_conflict: 1.5,",
     "zones.z.paths.P2.entry_before_conflict", "before the path's start"),
    ("sign: yield}", "sign: yield, stop_line: 9.0}", "zones.z.paths.P2.stop_line",
     "outside the zone"),
    ("priority: true}", "priority: true, stop_line: 1.0}", "zones.z.paths.P1.stop_line",
     "needs a sign"),
    ("priority: true}", "priority: true, merging_zone: [2.0, 1.0]}",
     "zones.z.paths.P1.merging_zone", "must be an interval"),
    ("sign: yield}", "sign: maybe}", "zones.z.paths.P2.sign",
     "invalid enum value 'maybe' (choose none, yield, stop)"),
    ("P2: {entry: 0.0, length: 2.0", "P2: {entry: 1.5, length: 0.5", "zones.z.paths.P2",
     "inside the zone on P1 but not on P2"),
    ("length: 2.0}\n  b:", "length: 2.0, speed_limit: 0}\n  b:", "segments.a.speed_limit",
     "must be positive, got 0"),
    ("zones:\n  z:\n", "zones:\n  z:\n    kind: roundabout-ish\n", "zones.z.kind",
     "choose roundabout, intersection"),
    ("sign: yield}\n", "sign: yield}\n  z2:\n    paths:\n      P1: {entry: 2.0, length: 0.7}\n",
     "zones.z2.paths.P1", "overlaps zone z on path P1"),
    ("  c:  {start", "  d:  {after: a, length: 1.0}\n  c:  {start", "segments.d",
     "a lane with no successor"),
])
def test_mistakes_name_field_and_reason(old: str, new: str, field: str, reason: str) -> None:
    assert old in GOOD
    err = _error(GOOD.replace(old, new))
    assert err.field == field
    assert reason in err.reason


def test_speed_limits_become_zone_local_stretches_and_are_checked() -> None:
    """A limited segment inside a zone is the planner's stretch (zone-local); one outside the
    zones' [vmin, vmax] is refused naming the segment."""
    text = GOOD.replace("b:  {after: a, radius: 0.5, angle: 90}",
                        "b:  {after: a, radius: 0.5, angle: 90, speed_limit: 0.3}")
    road = decode_map(text, "m.yaml")
    zp = road.zones["z"].paths["P1"]
    assert len(zp.speed_limits) == 1 and zp.speed_limits[0] == pytest.approx((2.0, 2.5, 0.3))
    assert road.paths["P1"].speed_limit_at(2.2) == 0.3
    assert road.paths["P1"].speed_limit_at(1.0) == float("inf")
    assert road.zones["z"].kind == "other"
    check_speed_limits(road, 0.15, 0.5)
    with pytest.raises(InputError) as info:
        check_speed_limits(road, 0.35, 0.5)
    assert info.value.field == "segments.b.speed_limit"
    assert "outside the zones' [vmin, vmax] = [0.35, 0.5]" in info.value.reason


def test_lanes_driven_both_ways_are_refused() -> None:
    text = GOOD.replace("c:  {start: [1, -1, 90], length: 2.0}",
                        "c:  {start: [1.5, 0, 180], length: 1.0}")
    err = _error(text)
    assert err.field == "paths.P1" and "opposite directions" in err.reason


# P2 turns back across P1: up at x = x0, a half circle of radius r, down at x = x0 - 2r
U_TURN = """\
segments:
  a:  {start: [0, 0, 0], length: 2.0}
  c:  {start: [X0, -0.5, 90], length: 0.6}
  d:  {after: c, radius: R, angle: 180}
  e:  {after: d, length: 1.2}
paths:
  P1: {segments: [a]}
  P2: {segments: [c, d, e]}
zones:
  z:
    paths:
      P1: {entry: 0.0, length: 2.0, priority: true}
      P2: {entry: 0.0, length: 2.1, sign: yield}
"""


def test_paths_that_cross_twice_close_in_opposite_orders_are_refused() -> None:
    """Two crossings 0.2 m apart in opposite orders (the city's first four-ways: opposite
    left turns met head-on) are refused; 0.6 m apart they are two encounters."""
    err = _error(U_TURN.replace("X0", "1.1").replace("R", "0.1"))
    assert err.field == "zones.z.paths.P1"
    assert "meets P2 head-on" in err.reason and "(0.900, 0.000) and (1.100, 0.000)" in err.reason
    zone = decode_map(U_TURN.replace("X0", "1.3").replace("R", "0.3"), "m.yaml").zones["z"]
    assert [c.kind for c in zone.conflicts] == ["cross", "cross"]


def test_zone_entry_before_first_conflict_and_default_lines() -> None:
    text = GOOD.replace("P2: {entry: 0.0, length: 2.0, sign: yield}",
                        "P2: {entry_before_conflict: 0.5, exit_after_conflict: 0.5, sign: yield}")
    zp = decode_map(text, "m.yaml").zones["z"].paths["P2"]
    assert zp.entry_s == pytest.approx(0.5) and zp.length == pytest.approx(1.0)
    # the merging zone reaches CLEARANCE (0.15 m) either side of a right-angle crossing
    assert zp.merging_zone == pytest.approx((0.35, 0.65), abs=2e-3)
    assert zp.stop_line == zp.merging_zone[0]


def test_maps_by_name_or_path(tmp_path: Path) -> None:
    assert map_file("roundabout").name == "roundabout.yaml"
    path = _write(tmp_path, GOOD)
    assert load_map(str(path)).name == "bad"
    with pytest.raises(InputError, match="no map of that name .*roundabout"):
        map_file("nowhere")
    with pytest.raises(InputError, match="no such map file"):
        map_file(str(tmp_path / "missing.yaml"))


@pytest.mark.hil
def test_show_writes_a_png(tmp_path: Path) -> None:
    out = tmp_path / "x.png"
    res = _run("show", "roundabout", "--out", str(out))
    assert res.returncode == 0, res.stderr
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(data) > 30_000  # a drawing, not an empty canvas


@pytest.mark.hil
def test_check_prints_a_summary() -> None:
    res = _run("check", "roundabout")
    assert res.returncode == 0, res.stderr
    for text in ("P1       9.8000 m  closed",
                 "zone roundabout (roundabout): 3 paths, conflict points: 3",
                 "merge    P2 s=5.4000  P3 s=3.4000", "near misses", "yield at"):
        assert text in res.stdout


def test_the_format_example_in_the_docstring_loads() -> None:
    import textwrap

    import mainframe.mapfile as mf

    doc = mf.__doc__ or ""
    text = textwrap.dedent(doc[doc.index("    name: example"):doc.index("A segment is placed")])
    m = decode_map(text, "<docstring>")
    assert [(c.kind, round(c.s_i, 4)) for c in m.zones["roundabout"].conflicts] == [
        ("cross", 2.2047), ("cross", 5.0245)]
