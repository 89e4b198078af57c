"""Road maps as human-editable YAML files, decoded into typed structs and checked on load.

    name: example                         # optional, defaults to the file name
    segments:                             # the database of lines and arcs
      p1_in:   {start: [-2.8292, -0.5, 0], length: 2.8292}   # x [m], y [m], heading [deg]
      p1_ring: {after: p1_in, radius: 0.5, angle: 180}       # starts where p1_in ends
      p1_out:  {after: p1_ring, length: 0.9, curvature: 0}   # [1/m], + turns left
      feed:    {before: p1_in, length: 0.5}                  # ends where p1_in starts
      p2:      {start: [-0.6245, -1.5, 90], length: 2.5}
    paths:
      P1: {segments: [feed, p1_in, p1_ring, p1_out]}         # add `closed: true` for a loop
      P2: {segments: [p2]}
    zones:
      roundabout:
        paths:
          P1: {entry: 0.5, length: 5.3, sign: yield}         # entry: s along the path [m]
          P2: {entry_before_conflict: 0.8, exit_after_conflict: 0.5, priority: true}

A segment is placed by exactly one of `start`, `after` (continue another's end) or `before`
(end at another's start), and shaped by `length` (+ `curvature`, 0 for a line) or by
`radius` + `angle` (degrees, positive to the left). Zone paths take `entry` or
`entry_before_conflict`; `exit`, `length` or `exit_after_conflict`; optional
`merging_zone: [from, to]` and `stop_line` (zone-local [m]), `sign` (none, yield, stop),
`priority`; a zone's `kind` (roundabout, intersection, merge, speed_reduction, …) names the
bottleneck in the results, and `at: [x, y]` with `within` (1 m) keeps to the conflicts near
that point when placing entries and exits (routes that meet in several places). A segment's
`speed_limit` [m/s] lowers the limit on it: the planner's vmax on that stretch inside a
zone, IDM's desired speed outside. Conflict points
are never written here: `mainframe.conflicts` computes them.

Every mistake is an InputError naming the file, the field (`paths.P1.segments[2]`) and why.
"""

from __future__ import annotations

import functools
import math
import re
from pathlib import Path as FilePath
from typing import Any, TypeVar, get_args

import msgspec

from mainframe.conflicts import ZonePathSpec, ZoneSpec, build_zones
from mainframe.roadmap import JOINT_TOL, Path, Pose, RoadMap, Segment, joint_gap, lead_to
from mainframe.routing import dead_ends
from mainframe.zone import Sign, ZoneKind
from minicity.errors import InputError

MAPS_DIR = FilePath(__file__).parent / "maps"  # the shipped maps, found by name
_T = TypeVar("_T")


class SegmentFile(msgspec.Struct, forbid_unknown_fields=True):
    start: tuple[float, float, float] | None = None  # x [m], y [m], heading [deg]
    after: str | None = None
    before: str | None = None
    length: float | None = None  # [m]
    curvature: float | None = None  # [1/m]
    radius: float | None = None  # [m]
    angle: float | None = None  # [deg]
    speed_limit: float | None = None  # [m/s] a lower limit on this segment


class PathFile(msgspec.Struct, forbid_unknown_fields=True):
    segments: list[str]
    closed: bool = False


class ZonePathFile(msgspec.Struct, forbid_unknown_fields=True):
    entry: float | None = None  # [m]
    entry_before_conflict: float | None = None  # [m]
    exit: float | None = None  # [m]
    length: float | None = None  # [m]
    exit_after_conflict: float | None = None  # [m]
    merging_zone: tuple[float, float] | None = None  # [m]
    sign: Sign = "none"
    stop_line: float | None = None  # [m]
    priority: bool = False


class ZoneFile(msgspec.Struct, forbid_unknown_fields=True):
    paths: dict[str, Any]
    kind: ZoneKind = "other"
    at: tuple[float, float] | None = None  # [m] only the conflicts near it place the zone
    within: float = 1.0  # [m]


class MapFile(msgspec.Struct, forbid_unknown_fields=True):
    segments: dict[str, Any]
    paths: dict[str, Any]
    zones: dict[str, Any] = {}
    name: str | None = None
    description: str = ""


def map_names() -> list[str]:
    """Names of the shipped maps."""
    return sorted(p.stem for p in MAPS_DIR.glob("*.yaml"))


def map_file(ref: str) -> FilePath:
    """A map reference (a shipped map's name or a file path) as a file path."""
    path = FilePath(ref)
    if path.suffix in (".yaml", ".yml") or path.exists() or "/" in ref:
        if not path.is_file():
            raise InputError(ref, "", "no such map file")
        return path
    path = MAPS_DIR / f"{ref}.yaml"
    if not path.is_file():
        raise InputError(ref, "", f"no map of that name (shipped: {', '.join(map_names())})")
    return path


def load_map(ref: str) -> RoadMap:
    """Read, decode and check a map given by name or path. A map is immutable and its
    conflicts cost ~0.4 s to compute for the city: one process (a sim, a fleet host) loads
    each file once, again only if the file changed."""
    path = map_file(ref)
    try:
        text = path.read_bytes()
    except OSError as exc:
        raise InputError(str(path), "", exc.strerror or str(exc)) from exc
    return _decoded(text, str(path), path.stem)


@functools.lru_cache(maxsize=16)
def _decoded(text: bytes, source: str, default_name: str) -> RoadMap:
    return decode_map(text, source, default_name=default_name)


def decode_map(text: str | bytes, source: str, default_name: str = "map") -> RoadMap:
    """Decode a map's YAML text; `source` names it in error messages."""
    try:
        raw = msgspec.yaml.decode(text, type=MapFile, strict=False)
    except msgspec.ValidationError as exc:
        raise _type_error(source, "", exc) from exc
    except msgspec.DecodeError as exc:
        raise InputError(source, *_yaml_error(str(exc))) from exc
    segments = _Segments(source, raw.segments).resolve_all()
    paths = {pid: _path(source, pid, spec, segments) for pid, spec in raw.paths.items()}
    specs = [_zone(source, zid, spec, paths) for zid, spec in raw.zones.items()]
    zones = build_zones(paths, specs, source)
    road = RoadMap(raw.name or default_name, segments, paths, zones, source)
    for sid in dead_ends(road):
        raise InputError(source, f"segments.{sid}", "no segment starts where it ends and it "
                         "ends no path: a lane with no successor")
    return road


def check_speed_limits(road: RoadMap, vmin: float, vmax: float) -> None:
    """Every segment's speed limit within the zones' [vmin, vmax]: below vmin no plan can
    keep it, above vmax it is no limit (InputError naming the segment)."""
    for sid, seg in road.segments.items():
        lim = seg.speed_limit
        if lim is not None and not vmin <= lim <= vmax:
            raise InputError(road.source, f"segments.{sid}.speed_limit", f"{lim} m/s is "
                             f"outside the zones' [vmin, vmax] = [{vmin:g}, {vmax:g}] m/s")


def _convert(source: str, field: str, value: Any, kind: type[_T]) -> _T:
    try:
        return msgspec.convert(value, kind, strict=False)
    except msgspec.ValidationError as exc:
        raise _type_error(source, field, exc) from exc


def _type_error(source: str, field: str, exc: msgspec.ValidationError) -> InputError:
    """msgspec's 'Expected `float`, got `str` - at `$.length`' as field + reason."""
    m = re.fullmatch(r"(.*?)(?: - at `\$(.*)`)?", str(exc), re.S)
    assert m is not None
    reason, at = m.group(1).replace("`", ""), m.group(2) or ""
    reason = reason[:1].lower() + reason[1:]
    if at.endswith(".sign"):
        reason += f" (choose {', '.join(get_args(Sign))})"
    if at.endswith(".kind"):
        reason += f" (choose {', '.join(get_args(ZoneKind))})"
    return InputError(source, (field + at).lstrip(".") or "(top level)", reason)


def _yaml_error(message: str) -> tuple[str, str]:
    """(field, reason) from a YAML parser message: the line it failed at and what it found."""
    lines = [ln.strip() for ln in message.splitlines()]
    where = [re.search(r"line (\d+), column (\d+)", ln) for ln in lines]
    marks = [m for m in where if m]
    field = f"line {marks[-1].group(1)}, column {marks[-1].group(2)}" if marks else ""
    reason = "; ".join(ln for ln in lines if ln and not ln.startswith("in ")) or "bad YAML"
    return field, f"YAML syntax: {reason}"


class _Segments:
    """Place every segment; `after` / `before` chains are followed, cycles refused."""

    def __init__(self, source: str, raw: dict[str, Any]) -> None:
        self.source = source
        self.specs = {sid: _convert(source, f"segments.{sid}", v, SegmentFile)
                      for sid, v in raw.items()}
        self.done: dict[str, Segment] = {}

    def fail(self, sid: str, key: str, reason: str) -> InputError:
        return InputError(self.source, f"segments.{sid}" + (f".{key}" if key else ""), reason)

    def resolve_all(self) -> dict[str, Segment]:
        for sid in self.specs:
            self.resolve(sid, [])
        return self.done

    def shape(self, sid: str, f: SegmentFile) -> tuple[float, float]:
        """(length [m], curvature [1/m]) from either way of writing it."""
        if f.length is not None and f.radius is None and f.angle is None:
            length, curvature = f.length, f.curvature or 0.0
            if not length > 0.0:
                raise self.fail(sid, "length", f"must be positive, got {length}")
        elif f.radius is not None and f.angle is not None and f.length is None \
                and f.curvature is None:
            if not f.radius > 0.0:
                raise self.fail(sid, "radius", f"must be positive, got {f.radius}")
            if f.angle == 0.0:
                raise self.fail(sid, "angle", "must not be 0 (write a line with length)")
            length = abs(math.radians(f.angle)) * f.radius
            curvature = math.copysign(1.0 / f.radius, f.angle)
        else:
            raise self.fail(sid, "", "give length (and curvature), or radius and angle")
        if abs(curvature) * length > 2.0 * math.pi + 1e-9:
            raise self.fail(sid, "", "an arc may turn at most 360°; split it")
        return length, curvature

    def resolve(self, sid: str, stack: list[str]) -> Segment:
        if sid in self.done:
            return self.done[sid]
        if sid in stack:
            raise self.fail(stack[0], "", f"placement goes round in a circle: "
                            f"{' -> '.join([*stack, sid])}")
        f = self.specs[sid]
        length, curvature = self.shape(sid, f)
        given = [k for k in ("start", "after", "before") if getattr(f, k) is not None]
        if len(given) != 1:
            raise self.fail(sid, "", "give exactly one of start, after, before")
        ref = f.after if f.after is not None else f.before
        if ref is not None and ref not in self.specs:
            raise self.fail(sid, given[0], f"unknown segment {ref!r}")
        if f.start is not None:
            x, y, heading = f.start
            start = Pose(x, y, math.radians(heading))
        elif f.after is not None:
            start = self.resolve(f.after, [*stack, sid]).end
        else:
            nxt = self.resolve(ref or "", [*stack, sid]).pose_at(0.0)
            start = lead_to(nxt, length, curvature)
        if f.speed_limit is not None and not f.speed_limit > 0.0:
            raise self.fail(sid, "speed_limit", f"must be positive, got {f.speed_limit}")
        seg = Segment(sid, start.x, start.y, math.remainder(start.heading, 2.0 * math.pi),
                      length, curvature, f.speed_limit)
        self.done[sid] = seg
        return seg


def _path(source: str, pid: str, raw: Any, segments: dict[str, Segment]) -> Path:
    f = _convert(source, f"paths.{pid}", raw, PathFile)
    where = f"paths.{pid}"
    if not f.segments:
        raise InputError(source, f"{where}.segments", "a path needs at least one segment")
    segs: list[Segment] = []
    for k, sid in enumerate(f.segments):
        if sid not in segments:
            raise InputError(source, f"{where}.segments[{k}]", f"unknown segment {sid!r}")
        seg = segments[sid]
        if segs:
            _check_joint(source, f"{where}.segments[{k}]", segs[-1], seg, f"{sid!r} starts",
                         f"the end of {segs[-1].id!r}")
        segs.append(seg)
    if f.closed:
        _check_joint(source, f"{where}.closed", segs[-1], segs[0], "the path's start is",
                     f"its end ({segs[-1].id!r})")
    return Path(pid, tuple(segs), f.closed)


def _check_joint(source: str, field: str, a: Segment, b: Segment, what: str, of: str) -> None:
    dpos, dhead = joint_gap(a.end, b.pose_at(0.0))
    if dpos > JOINT_TOL:
        raise InputError(source, field, f"{what} {dpos * 1e3:.1f} mm from {of} (limit 1 mm)")
    if dhead > JOINT_TOL:
        raise InputError(source, field, f"{what} at {math.degrees(dhead):.2f}° to {of} "
                         f"(limit {math.degrees(JOINT_TOL):.2f}°)")


def _zone(source: str, zid: str, raw: Any, paths: dict[str, Path]) -> ZoneSpec:
    f = _convert(source, f"zones.{zid}", raw, ZoneFile)
    out: list[ZonePathSpec] = []
    for pid, v in f.paths.items():
        where = f"zones.{zid}.paths.{pid}"
        if pid not in paths:
            raise InputError(source, where, f"unknown path {pid!r}")
        z = _convert(source, where, v, ZonePathFile)
        _one_of(source, where, z, ("entry", "entry_before_conflict"))
        _one_of(source, where, z, ("exit", "length", "exit_after_conflict"))
        out.append(ZonePathSpec(pid, z.entry, z.entry_before_conflict, z.exit, z.length,
                                z.exit_after_conflict, z.merging_zone, z.sign, z.stop_line,
                                z.priority))
    if not out:
        raise InputError(source, f"zones.{zid}.paths", "a zone needs at least one path")
    if not f.within > 0.0:
        raise InputError(source, f"zones.{zid}.within", f"{f.within} m: must be positive")
    return ZoneSpec(zid, tuple(out), f.kind, f.at, f.within)


def _one_of(source: str, where: str, z: ZonePathFile, keys: tuple[str, ...]) -> None:
    given = [k for k in keys if getattr(z, k) is not None]
    if len(given) != 1:
        raise InputError(source, f"{where}.{(given or keys)[-1]}",
                         f"give exactly one of {', '.join(keys)}")
