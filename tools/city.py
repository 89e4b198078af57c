"""Writes the city: `python tools/city.py` → mainframe/maps/city.yaml and the vehicles of
mainframe/scenarios/city.yaml (its header and variants are kept).

The lab's floor (6.1 m square) holds a grid of six blocks (streets 1.6 m apart, inner streets
two-way, lanes 0.18 m apart), a one-way ring road round them with a two-lane roundabout at
each end of the middle street, and a beltway outside with a passing lane, a school zone, and
an inner lane that starts and ends (a lane change, a lane drop). Every route is a closed loop
drawn by a turtle (straights and arcs, right-hand traffic); routes that share a lane share
it exactly, and `mainframe.conflicts` finds where they meet. Each zone is placed by `at` /
`within` on the meetings near one point.
"""
from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import TextIO

LANE = 0.09  # half the spacing of a two-way street's lanes
TURN = 0.3  # left turns at the ring road's junctions
# left turns at the four-ways: wide enough that opposite left turns pass in front of each
# other 0.2 m apart (at 0.3 m they met head-on, 6 mm apart, crossing twice)
X_TURN = 0.55
CORNER = 0.6  # the ring road's corners
DROP_ENTRY = 1.3  # the lane drop's zone entry on the dropped lane, before its meeting
RHO = 0.3  # roundabout entry / exit arcs
XS = (-2.4, -0.8, 0.8, 2.4)  # streets x
YS = (-1.6, 0.0, 1.6)
BX, BY = 3.2, 3.0  # the beltway


def u(deg: float) -> tuple[float, float]:
    return math.cos(math.radians(deg)), math.sin(math.radians(deg))


class Turtle:
    def __init__(self, name: str, x: float, y: float, h: float) -> None:
        self.name, self.x, self.y, self.h = name, x, y, h
        self.segs: list[tuple[str, dict]] = []
        self.x0, self.y0, self.h0 = x, y, h
        self.s = 0.0
        self.marks: dict[str, float] = {}

    def mark(self, name: str) -> None:
        self.marks[name] = round(self.s, 9)

    def _add(self, **shape: float) -> str:
        """The next segment: the first placed at its start, the others after the one
        before (exact joints; full-precision numbers close each loop to ~1e-15 m)."""
        sid = f"{self.name}_{len(self.segs) + 1:02d}"
        place: dict = {"after": self.segs[-1][0]} if self.segs else {
            "start": [self.x, self.y, self.h]}
        self.segs.append((sid, {**place, **shape}))
        return sid

    def f(self, length: float, **extra: float) -> str:
        assert length > 1e-6, (self.name, length)
        sid = self._add(length=length, **extra)
        dx, dy = u(self.h)
        self.x += dx * length
        self.y += dy * length
        self.s += length
        return sid

    def to_x(self, x: float, **extra: float) -> str:
        assert abs(math.sin(math.radians(self.h))) < 1e-9
        return self.f((x - self.x) * math.cos(math.radians(self.h)), **extra)

    def to_y(self, y: float, **extra: float) -> str:
        assert abs(math.cos(math.radians(self.h))) < 1e-9
        return self.f((y - self.y) * math.sin(math.radians(self.h)), **extra)

    def arc(self, r: float, ang: float) -> str:
        sid = self._add(radius=r, angle=ang)
        # centre to the left (ang > 0) or right
        side = 90.0 if ang > 0 else -90.0
        cx, cy = self.x + r * u(self.h + side)[0], self.y + r * u(self.h + side)[1]
        a0 = self.h - side
        a1 = a0 + ang
        self.x, self.y = cx + r * u(a1)[0], cy + r * u(a1)[1]
        self.h = (self.h + ang) % 360.0
        self.s += r * math.radians(abs(ang))
        return sid

    def left(self, r: float = TURN) -> str:
        return self.arc(r, 90.0)

    def roundabout(self, c: tuple[float, float], radius: float, arm_in: float,
                   arm_out: float) -> None:
        """From the incoming lane of arm `arm_in` (bearing from the centre) round a CCW ring
        of `radius` to the outgoing lane of `arm_out`."""
        t = math.sqrt((radius + RHO) ** 2 - (LANE + RHO) ** 2)
        # incoming: lane point where the entry arc starts
        bx, by = u(arm_in)
        ox, oy = u(arm_in + 90.0)
        px, py = c[0] + t * bx + LANE * ox, c[1] + t * by + LANE * oy
        self._go_to(px, py)
        cen = (c[0] + t * bx + (LANE + RHO) * ox, c[1] + t * by + (LANE + RHO) * oy)
        alpha = math.degrees(math.atan2(cen[1] - c[1], cen[0] - c[0]))
        turn = ((arm_in + 180.0) - (alpha + 90.0)) % 360.0
        self.arc(RHO, -turn)
        # exit arc centre
        bx2, by2 = u(arm_out)
        qx, qy = u(arm_out - 90.0)
        cen2 = (c[0] + t * bx2 + (LANE + RHO) * qx, c[1] + t * by2 + (LANE + RHO) * qy)
        beta = math.degrees(math.atan2(cen2[1] - c[1], cen2[0] - c[0]))
        ring = (beta - alpha) % 360.0
        self.arc(radius, ring)
        turn2 = ((beta + 90.0) - arm_out) % 360.0
        self.arc(RHO, -turn2)
        ex, ey = c[0] + t * bx2 + LANE * qx, c[1] + t * by2 + LANE * qy
        assert math.hypot(self.x - ex, self.y - ey) < 1e-6, (self.name, self.x, self.y, ex, ey)

    def _go_to(self, x: float, y: float) -> None:
        dx, dy = u(self.h)
        d = (x - self.x) * dx + (y - self.y) * dy
        off = -(x - self.x) * dy + (y - self.y) * dx
        assert abs(off) < 1e-6, (self.name, off)
        self.f(d)

    def lane_change(self, side: float, offset: float = 2 * LANE, length: float = 1.2) -> None:
        th = math.degrees(2.0 * math.atan(offset / length))
        r = length / (2.0 * math.sin(math.radians(th)))
        self.arc(r, side * th)
        self.arc(r, -side * th)

    def closed(self) -> list[str]:
        assert math.hypot(self.x - self.x0, self.y - self.y0) < 1e-6, (
            self.name, self.x, self.y, self.x0, self.y0)
        assert abs((self.h - self.h0 + 180) % 360 - 180) < 1e-6, (self.name, self.h, self.h0)
        return [s for s, _ in self.segs]


RW = (XS[0] + LANE, 0.0)  # west roundabout centre: the ring road's lane passes west of it
RE = (XS[3] - LANE, 0.0)
R_OUT, R_IN = 0.48, 0.3  # the inner lane at the cars' tightest turn


def ring_road() -> Turtle:
    t = Turtle("o", 0.0, YS[2], 180.0)  # from the middle of its north side, westward
    t.to_x(XS[0] + CORNER)
    t.left(CORNER)
    t.roundabout(RW, R_OUT, 90.0, 270.0)
    t.to_y(YS[0] + CORNER)
    t.left(CORNER)
    t.to_x(XS[3] - CORNER)
    t.left(CORNER)
    t.roundabout(RE, R_OUT, 270.0, 90.0)
    t.to_y(YS[2] - CORNER)
    t.left(CORNER)
    t.to_x(0.0)
    return t


def block(col: int, row: int) -> Turtle:
    """The CCW loop round block (col, row): its lanes keep the block on their left."""
    x0, x1, y0, y1 = XS[col], XS[col + 1], YS[row], YS[row + 1]
    west, east, south = col == 0, col == 2, row == 0
    yb = y0 if south else y0 - LANE  # bottom edge, eastbound
    xr = x1 if east else x1 + LANE  # right edge, northbound
    yt = y1 if not south else y1 + LANE  # top edge, westbound
    xl = x0 if west else x0 - LANE  # left edge, southbound
    t = Turtle(f"b{row}{col}", (x0 + x1) / 2.0, yb, 0.0)

    def r(y: float) -> float:
        return X_TURN if y == YS[1] else TURN  # the middle street's corners are four-ways
    if east and south:
        t.to_x(x1 - CORNER)
        t.left(CORNER)
    elif east:
        t.roundabout(RE, R_IN, 180.0, 90.0)
    else:
        t.to_x(xr - r(y0))
        t.left(r(y0))
    if east and south:
        t.roundabout(RE, R_IN, 270.0, 180.0)
    elif east:
        t.to_y(y1 - CORNER)
        t.left(CORNER)
    else:
        t.to_y(yt - r(y1))
        t.left(r(y1))
    if west and not south:
        t.to_x(x0 + CORNER)
        t.left(CORNER)
    elif west:
        t.roundabout(RW, R_IN, 0.0, 270.0)
    else:
        t.to_x(xl + r(y1))
        t.left(r(y1))
    if west and south:
        t.to_y(y0 + CORNER)
        t.left(CORNER)
    elif west:
        t.roundabout(RW, R_IN, 90.0, 0.0)
    else:
        t.to_y(yb + r(y0))
        t.left(r(y0))
    t.to_x(t.x0)
    return t


def beltway(name: str, passing: bool, drop: bool) -> Turtle:
    """The beltway, CCW; `passing`: the left lane of the south side; `drop`: the inner lane
    of the north side, which ends into the outer one."""
    t = Turtle(name, -BX, 2.2, 270.0)  # from its west side (room there for the label)
    t.to_y(-BY + CORNER)
    t.left(CORNER)
    if passing:
        t.to_x(-1.8)
        t.lane_change(+1.0)
        t.to_x(1.8 - 1.2)
        t.lane_change(-1.0)
    t.to_x(BX - CORNER)
    t.mark("school_in")
    t.left(CORNER)
    t.to_y(-1.0)
    t.mark("sign")
    t.to_y(0.5, speed_limit=0.3)  # the speed-reduction stretch
    t.to_y(BY - CORNER)
    t.left(CORNER)
    if drop:
        t.to_x(2.0)
        t.lane_change(+1.0)  # into the inner lane (left of westbound)
        t.to_x(-0.6)
        t.lane_change(-1.0)  # the lane ends: back into the outer one
    t.to_x(-BX + CORNER)
    t.left(CORNER)
    t.to_y(2.2)
    return t


BELT = ["belt", "belt_passing", "belt_inner"]
# (zone, kind, at, within, {path: baseline sign}); "priority" drives, "yield" / "stop" wait
ZONES = [
    ("x_west", "intersection", (XS[1], 0.0), 0.35,
     {"b00": "stop", "b01": "stop", "b10": "stop", "b11": "stop"}),
    ("x_east", "intersection", (XS[2], 0.0), 0.35,
     {"b01": "stop", "b02": "stop", "b11": "stop", "b12": "stop"}),
    ("t_sw", "junction", (XS[1], YS[0]), 0.5, {"o": "priority", "b00": "yield", "b01": "yield"}),
    ("t_se", "junction", (XS[2], YS[0]), 0.5, {"o": "priority", "b01": "yield", "b02": "yield"}),
    ("t_nw", "junction", (XS[1], YS[2]), 0.5, {"o": "priority", "b10": "yield", "b11": "yield"}),
    ("t_ne", "junction", (XS[2], YS[2]), 0.5, {"o": "priority", "b11": "yield", "b12": "yield"}),
    ("rb_west", "roundabout", RW, 0.8, {"o": "yield", "b00": "yield", "b10": "yield"}),
    ("rb_east", "roundabout", RE, 0.8, {"o": "yield", "b02": "yield", "b12": "yield"}),
    ("passing", "passing", (0.0, -BY), 2.0,
     {"belt": "priority", "belt_passing": "yield", "belt_inner": "priority"}),
    ("lane_change", "lane_change", (2.0, BY), 0.3,
     {"belt": "priority", "belt_passing": "priority", "belt_inner": "priority"}),
    ("lane_drop", "lane_drop", (-1.8, BY), 0.5,
     {"belt": "priority", "belt_passing": "priority", "belt_inner": "yield"}),
]


def zones(lines: list[Turtle], out: TextIO) -> None:
    by = {t.name: t for t in lines}
    print("\nzones:", file=out)
    for zid, kind, at, within, paths in ZONES:
        print(f"  {zid}:", file=out)
        print(f"    kind: {kind}", file=out)
        print(f"    at: [{at[0]:g}, {at[1]:g}]", file=out)
        print(f"    within: {within}", file=out)
        print("    paths:", file=out)
        exit_after = 1.0 if kind == "lane_change" else 0.3
        for pid, sign in paths.items():
            rule = "priority: true" if sign == "priority" else f"sign: {sign}"
            # the dropped lane's connector starts 1.2 m before it meets the outer lane: its
            # yield line comes before that (at 0.6 m the line sat halfway along it, a car
            # stopped there already reached into the lane it yields to)
            before = DROP_ENTRY if kind == "lane_drop" and sign == "yield" else 0.6
            print(f"      {pid}: {{entry_before_conflict: {before}, exit_after_conflict: "
                  f"{exit_after}, {rule}}}", file=out)
    print("  school:", file=out)
    print("    kind: speed_reduction", file=out)
    print("    paths:", file=out)
    for pid in BELT:
        m = by[pid].marks
        print(f"      {pid}: {{entry: {m['school_in']}, exit: {m['sign'] + 0.3:.6f}}}", file=out)


ROOT = Path(__file__).resolve().parent.parent
MAP_HEADER = """\
# The city (written by tools/city.py; edit that and run it again): the lab's 6.1 m floor, on
# 6.4 x 6.0 m between lane centres. Six blocks on a grid (streets at x = -2.4, -0.8, 0.8,
# 2.4 and y = -1.6, 0, 1.6; inner streets two-way, lanes 0.18 m apart), each with a route
# round it (b<row><col>, counter-clockwise, right-hand traffic); the one-way ring road `o`
# round them all; a two-lane roundabout where the middle street meets the ring road at each
# end (the ring road on the outer lane, the blocks' 270-degree turns on the inner); and a
# beltway outside with a passing lane on its south side, a school zone (0.3 m/s) on its
# east side and an inner lane on its north side that starts (a lane change) and ends into
# the outer one (a lane drop): routes belt, belt_passing, belt_inner.
# 12 control zones, each placed by `at` / `within` on the meetings near one point: the two
# four-way intersections of the middle street (x_west, x_east, 1.6 m apart), four three-way
# junctions on the ring road (t_*), the roundabouts (rb_west, rb_east), passing, lane_change,
# lane_drop, school. Signs and priorities are the baseline's (stop at the four-ways, yield
# into the ring road and the roundabouts, the drop's lane yields).
# Units: metres; headings and angles in degrees, positive counter-clockwise (left).
name: city
description: six blocks, a ring road with two roundabouts, a beltway; 12 control zones

"""
# cars per route (50) and in the `small` variant (10); laps of each route per car
CARS = {"o": 4, "b00": 3, "b01": 3, "b02": 3, "b10": 3, "b11": 3, "b12": 3,
        "belt": 10, "belt_passing": 9, "belt_inner": 9}
SMALL = {"o": 1, "b00": 1, "b01": 1, "b02": 1, "b10": 1, "b11": 1, "b12": 1, "belt": 1,
         "belt_passing": 1, "belt_inner": 1}
LAPS = {"o": 3, "belt": 2, "belt_passing": 2, "belt_inner": 2}  # blocks: 6
PHASE = {"belt": 0.2, "belt_passing": 0.5, "belt_inner": 0.8}  # the beltway's routes interleave
SPACING = 0.32  # [m] between any two cars' start points
MARGIN = 0.08  # [m] from a zone's exit to a start point, and (+ a car) before an entry


def main() -> None:
    lines = [ring_road()]
    for row in (0, 1):
        for col in (0, 1, 2):
            lines.append(block(col, row))
    lines += [beltway("belt", False, False), beltway("belt_passing", True, False),
              beltway("belt_inner", False, True)]
    for t in lines:
        t.closed()
    with (ROOT / "mainframe/maps/city.yaml").open("w") as out:
        out.write(MAP_HEADER)
        print("segments:", file=out)
        for t in lines:
            for sid, spec in t.segs:
                body = ", ".join(f"{k}: {v}" for k, v in spec.items())
                print(f"  {sid}: {{{body}}}", file=out)
        print("\npaths:", file=out)
        for t in lines:
            print(f"  {t.name}: {{closed: true, segments: [{', '.join(s for s, _ in t.segs)}]}}",
                  file=out)
        zones(lines, out)
    sys.path.insert(0, str(ROOT))
    from mainframe.mapfile import decode_map
    road = decode_map((ROOT / "mainframe/maps/city.yaml").read_text(), "city.yaml")
    (ROOT / "mainframe/scenarios/city.yaml").write_text(
        SCENARIO.format(cars=vehicles(road, CARS, "  "), small=vehicles(road, SMALL, "      ")))


SCENARIO = """\
# The city (written by tools/city.py): 50 CAVs on the routes of the `city` map, each starting
# outside its zones and lapping its loop (a block 6 times, the ring road 3, the beltway 2),
# then on, still coordinated, until every car is done. Every zone pass is planned by that
# zone's coordinator. Variants: `small` (10 cars, one per route: hil on this machine),
# `baseline` (the map's signs: four-way stops, yield lines; braking at the school's sign;
# no coordinated lane change).
name: city
description: 50 CAVs lapping the city's routes through 12 control zones
map: city
controller: optimal
duration_s: 240
runs: 1
stage_m: 1.0
limits: {{vmin: 0.15, vmax: 0.5, umin: -0.45, umax: 0.45}}
safety: {{gamma: 0.07, rho: 1.0}}
idm: {{v0: 0.4}}
mocap: {{rate_hz: 100, noise_mm: 0.5, noise_deg: 0.1, latency_ms: 2.0}}
variants:
  baseline: {{controller: baseline}}
  small:
    vehicles:
{small}vehicles:
{cars}"""


def _room(xy: tuple[float, float], placed: list[tuple[float, float]]) -> bool:
    return all(math.hypot(xy[0] - a, xy[1] - b) >= SPACING for a, b in placed)


def vehicles(road, counts: dict[str, int], indent: str) -> str:
    """The cars of `counts`, spread evenly over each route's stretches outside zones, none
    nearer another than SPACING; released 1.7 s apart per route."""
    placed: list[tuple[float, float]] = []
    out = []
    for pid, n in counts.items():
        p = road.paths[pid]
        spans = sorted((zp.entry_s, zp.entry_s + zp.length) for z in road.zones.values()
                       if (zp := z.paths.get(pid)))
        free = []
        for i, (_, b) in enumerate(spans):
            nxt = spans[(i + 1) % len(spans)][0] + (p.length if i + 1 == len(spans) else 0.0)
            lo, hi = b + MARGIN, nxt - MARGIN - 0.25
            if hi > lo:
                free.append((lo, hi))
        step = sum(h - lo for lo, h in free) / n
        cands = [(lo + 0.04 * k) % p.length for lo, h in free
                 for k in range(int((h - lo) / 0.04) + 1)]
        for j in range(n):
            d = (j + PHASE.get(pid, 0.5)) * step
            for lo, h in free:
                if d <= h - lo:
                    want = lo + d
                    break
                d -= h - lo
            best = min((c for c in cands if _room(p.pose(c)[:2], placed)),
                       key=lambda c: abs(p.delta(want, c)), default=None)
            if best is None:
                raise SystemExit(f"no room for car {j + 1} of {n} on route {pid}")
            placed.append(p.pose(best)[:2])
            out.append(f'{indent}- {{id: "{len(out) + 1}", path: {pid}, start_s: {best:.3f}, '
                       f'release_s: {4.0 + 1.7 * j:.2f}, entry_speed: 0.3, '
                       f'passes: {LAPS.get(pid, 6)}, lap_on: true}}\n')
    return "".join(out)


if __name__ == "__main__":
    main()
