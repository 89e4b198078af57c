"""A road map as OpenDRIVE 1.7 (`.xodr`), for the tools a lab already has (CARLA, esmini,
RoadRunner, the ASAM viewers). Pure: a map in, the document's text out.

Each segment is a road whose reference line is the segment itself: OpenDRIVE's `line` and
`arc` plan-view geometries are the map's own, so nothing is approximated. Each road has one
driving lane, to the right of its reference line and shifted left by half its width
(`laneOffset`), so that the lane's centre is the segment — the line the cars follow. Where a
path goes on from a segment to exactly one other and nothing else comes in, the two roads
link directly; where paths fork or join at a segment's end, the roads meet in a direct
junction (OpenDRIVE 1.7's junction without connecting roads, made for forks and merges).
Everything the map does not have — lane widths, speed limits, elevation — is left out, or
given as a stated default (`LANE_WIDTH`).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections import defaultdict

from mainframe.roadmap import RoadMap, Segment

LANE_WIDTH = 0.12  # [m] the map has no lane widths: a 1:25 lane (3 m full scale)


def _successions(m: RoadMap) -> tuple[dict[str, list[str]], dict[str, list[str]]]:
    """Each segment's successors and predecessors over every path, in the map's order."""
    succ: dict[str, list[str]] = defaultdict(list)
    pred: dict[str, list[str]] = defaultdict(list)
    for p in m.paths.values():
        ids = [s.id for s in p.segments]
        pairs = list(zip(ids, ids[1:], strict=False))
        if p.closed:
            pairs.append((ids[-1], ids[0]))
        for a, b in pairs:
            if b not in succ[a]:
                succ[a].append(b)
            if a not in pred[b]:
                pred[b].append(a)
    return succ, pred


def _geometry(parent: ET.Element, seg: Segment) -> None:
    g = ET.SubElement(parent, "geometry", s="0", x=_f(seg.x), y=_f(seg.y),
                      hdg=_f(seg.heading), length=_f(seg.length))
    if seg.curvature == 0.0:
        ET.SubElement(g, "line")
    else:
        ET.SubElement(g, "arc", curvature=_f(seg.curvature))


def _link(link: ET.Element, side: str, here: tuple[str, str], others: list[str],
          their_end: str, ids: dict[str, str], junction_id: dict[tuple[str, str], str]) -> None:
    """A road's predecessor or successor: the junction at this end, the junction at the one
    road's other end, or that road itself; nothing where paths neither go on nor fork."""
    if here in junction_id:
        ET.SubElement(link, side, elementType="junction", elementId=junction_id[here])
    elif len(others) == 1:
        (other,) = others
        if (their_end, other) in junction_id:
            ET.SubElement(link, side, elementType="junction",
                          elementId=junction_id[(their_end, other)])
        else:
            ET.SubElement(link, side, elementType="road", elementId=ids[other],
                          contactPoint=their_end)


def _f(x: float) -> str:
    return repr(float(x))


def to_xodr(m: RoadMap, date: str = "") -> str:
    """The map as an OpenDRIVE 1.7 document."""
    succ, pred = _successions(m)
    ids = {sid: str(k + 1) for k, sid in enumerate(m.segments)}
    # a junction at each segment end where paths fork, and at each start where they join
    forks = [a for a in m.segments if len(succ[a]) > 1]
    joins = [b for b in m.segments if len(pred[b]) > 1]
    junction_id: dict[tuple[str, str], str] = {}
    for k, key in enumerate([*(("end", a) for a in forks), *(("start", b) for b in joins)]):
        junction_id[key] = str(len(ids) + k + 1)
    root = ET.Element("OpenDRIVE")
    xs = [v for s in m.segments.values() for v in (s.x, s.end.x)]
    ys = [v for s in m.segments.values() for v in (s.y, s.end.y)]
    ET.SubElement(root, "header", revMajor="1", revMinor="7", name=m.name, version="1",
                  date=date, north=_f(max(ys)), south=_f(min(ys)), east=_f(max(xs)),
                  west=_f(min(xs)), vendor="minicity")
    for sid, seg in m.segments.items():
        road = ET.SubElement(root, "road", name=sid, length=_f(seg.length), id=ids[sid],
                             junction="-1")
        link = ET.SubElement(road, "link")
        _link(link, "predecessor", ("start", sid), pred[sid], "end", ids, junction_id)
        _link(link, "successor", ("end", sid), succ[sid], "start", ids, junction_id)
        plan = ET.SubElement(road, "planView")
        _geometry(plan, seg)
        lanes = ET.SubElement(road, "lanes")
        ET.SubElement(lanes, "laneOffset", s="0", a=_f(LANE_WIDTH / 2), b="0", c="0", d="0")
        section = ET.SubElement(lanes, "laneSection", s="0")
        centre = ET.SubElement(section, "center")
        ET.SubElement(centre, "lane", id="0", type="none", level="false")
        right = ET.SubElement(section, "right")
        lane = ET.SubElement(right, "lane", id="-1", type="driving", level="false")
        ET.SubElement(lane, "width", sOffset="0", a=_f(LANE_WIDTH), b="0", c="0", d="0")
        if seg.speed_limit is not None:  # a lower limit on this segment: the lane's record
            ET.SubElement(lane, "speed", sOffset="0", max=_f(seg.speed_limit), unit="m/s")
    for (where, sid), jid in junction_id.items():
        junction = ET.SubElement(root, "junction", id=jid, name=f"{where} of {sid}",
                                 type="direct")
        pairs = [(sid, b) for b in succ[sid]] if where == "end" else [
            (a, sid) for a in pred[sid]]
        for k, (a, b) in enumerate(pairs):
            ET.SubElement(junction, "connection", id=str(k), incomingRoad=ids[a],
                          linkedRoad=ids[b], contactPoint="start")
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") \
        + "\n"

