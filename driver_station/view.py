"""The station's window: a top-down view of the city that follows the driver's car, with a
speedometer, the car's mode, link health and warnings. pygame drawing only; what it shows
comes in a `ViewState` built by the station.

The map (roads, control zones, conflict points) is sampled once into world polylines; each
frame draws what of it is visible around the own car (north up, at the zoom the driver
chose: +/−), then the cars and the instruments over it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from types import ModuleType
from typing import Any

from driver_station.tracks import BodyState, car_id
from mainframe.roadmap import RoadMap
from vehicle_agent.bodies import corners

LANE_WIDTH = 0.14  # [m] drawn road width (3.5 m full scale)
FULL_SCALE = 25.0  # the testbed's scale 1:25, for km/h on the speedometer
DIAL_MAX = 0.6  # [m/s] speedometer full deflection
STALE_NS = 500_000_000  # a body unseen this long is drawn greyed

BG = (28, 31, 36)
ROAD = (70, 74, 82)
LANE = (140, 144, 150)
ZONE = (40, 128, 110)
CONFLICT = (225, 86, 64)
OTHER = (84, 176, 236)
OWN = (255, 140, 0)
STALE = (110, 110, 110)
TEXT = (232, 232, 232)
DIM = (160, 164, 170)
WARN = (255, 82, 70)
GOOD = (96, 208, 128)
CAUTION = (245, 200, 66)
MODE_COLOURS = {"manual": GOOD, "auto": OTHER, "idle": DIM, "stopping": CAUTION,
                "estop": WARN, "fault": WARN}


@dataclass
class ViewState:
    car: str
    station: str
    driver: str = ""
    input: str = ""
    own_body: str = ""
    bodies: list[BodyState] = field(default_factory=list)
    now_ns: int = 0
    speed: float | None = None  # [m/s] the car's (status), else estimated
    command_speed: float = 0.0  # [m/s]
    steer: float = 0.0  # [rad]
    max_steer: float = 0.4  # [rad]
    mode: str = ""  # the car's, from its status
    intent: str = "none"
    deadman: bool = False
    reverse: bool = False
    pose_age_ms: float | None = None
    status_age_ms: float | None = None
    command_hz: float = 0.0
    warnings: list[str] = field(default_factory=list)
    note: str = ""  # e.g. the scripted driver's leader, a calibration prompt
    prompt: str = ""  # shown large in the middle (calibration)


class View:
    def __init__(self, pygame: ModuleType, road: RoadMap, scale: float = 200.0) -> None:
        self.pg = pygame
        self.road = road
        self.scale = scale  # [px/m]
        self.fonts = {n: pygame.font.Font(None, n) for n in (18, 22, 28, 44)}
        self._bounds = _bounds(road)
        self._roads = [([(p.x, p.y) for p in _samples(path, 0.0, path.length)], path.closed)
                       for path in road.paths.values()]
        self._zones = []
        for zone in road.zones.values():
            for zp in zone.paths.values():
                path = road.paths[zp.path]
                self._zones.append([(p.x, p.y) for p in
                                    _samples(path, zp.entry_s, zp.entry_s + zp.length)])
        self._labels: list[tuple[str, float, float, tuple[int, int, int]]] = []
        for path in road.paths.values():
            for s in (0.0, path.length / 2):
                q = path.pose(s)
                self._labels.append((path.id, q.x, q.y, DIM))
        for zone in road.zones.values():
            first = next(iter(zone.paths.values()), None)
            if first is not None:
                mid = road.paths[first.path].pose(first.entry_s + first.length / 2)
                self._labels.append((f"zone {zone.id}", mid.x, mid.y + 0.3, ZONE))
        self._conflicts = [(c.x, c.y) for z in road.zones.values() for c in z.conflicts]

    def zoom(self, factor: float) -> None:
        self.scale = max(40.0, min(800.0, self.scale * factor))

    # --- the map, drawn where it is visible --------------------------------------------
    def _map(self, screen: Any, cx: float, cy: float) -> None:
        pg, k = self.pg, self.scale
        w, h = screen.get_size()
        half_w, half_h = w / 2 / k + 0.3, h / 2 / k + 0.3

        def visible(x: float, y: float) -> bool:
            return abs(x - cx) <= half_w and abs(y - cy) <= half_h

        def px(x: float, y: float) -> tuple[float, float]:
            return w / 2 + (x - cx) * k, h / 2 - (y - cy) * k

        width = max(2, round(LANE_WIDTH * k))
        for pts, _closed in self._roads:
            for run in _runs(pts, visible):
                line = [px(x, y) for x, y in run]
                pg.draw.lines(screen, ROAD, False, line, width)
                for end in (line[0], line[-1]):
                    pg.draw.circle(screen, ROAD, end, width / 2)
        for pts in self._zones:
            for run in _runs(pts, visible):
                pg.draw.lines(screen, ZONE, False, [px(x, y) for x, y in run], max(2, width // 3))
        for pts, _closed in self._roads:
            for run in _runs(pts, visible):
                line = [px(x, y) for x, y in run]
                for i in range(0, len(line) - 1, 4):
                    pg.draw.line(screen, LANE, line[i], line[i + 1], 1)
        for x, y in self._conflicts:
            if visible(x, y):
                pg.draw.circle(screen, CONFLICT, px(x, y), max(4, round(0.03 * k)), 2)
        for text, x, y, colour in self._labels:
            if visible(x, y):
                self._text(screen, text, px(x, y), 18, colour)

    # --- each frame -------------------------------------------------------------------
    def draw(self, screen: Any, st: ViewState) -> None:
        w, h = screen.get_size()
        own = next((b for b in st.bodies if b.body == st.own_body), None)
        if own is not None:  # follow the own car, north up
            cx, cy = own.x, own.y
        else:
            x0, y0, x1, y1 = self._bounds
            cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
        screen.fill(BG)
        self._map(screen, cx, cy)
        k = self.scale

        def px(x: float, y: float) -> tuple[float, float]:
            return w / 2 + (x - cx) * k, h / 2 - (y - cy) * k

        reach = max(w, h) / k  # [m] bodies further from the centre are off screen
        for b in sorted(st.bodies, key=lambda b: b.body == st.own_body):
            if abs(b.x - cx) <= reach and abs(b.y - cy) <= reach:
                self._body(screen, b, st, px)
        self._instruments(screen, st)

    def _body(self, screen: Any, b: BodyState, st: ViewState,
              px: Callable[[float, float], tuple[float, float]]) -> None:
        pg = self.pg
        mine = b.body == st.own_body
        stale = st.now_ns - b.t_ns > STALE_NS
        colour = STALE if stale else (OWN if mine else OTHER)
        cid = car_id(b.body)
        if cid is None:  # not a car (a drone, a marker): a dot and its name
            x, y = px(b.x, b.y)
            pg.draw.circle(screen, colour, (x, y), 5)
            self._text(screen, b.body, (x, y - 14), 18, colour)
            return
        pts = [px(x, y) for x, y in corners(b.x, b.y, b.yaw)]
        if mine:  # a white rim around the highlighted car
            pg.draw.polygon(screen, TEXT, _grow(pts, 3.0), 0)
            pg.draw.polygon(screen, colour, pts, 0)
        else:
            pg.draw.polygon(screen, colour, pts, 0)
        front = ((pts[1][0] + pts[2][0]) / 2, (pts[1][1] + pts[2][1]) / 2)
        pg.draw.line(screen, BG, _centre(pts), front, 2)
        label = cid if not mine else f"{cid} (you)"
        c = _centre(pts)
        self._text(screen, label, (c[0], c[1] - 0.09 * self.scale - 8), 22 if mine else 18,
                   colour)

    def _instruments(self, screen: Any, st: ViewState) -> None:
        pg = self.pg
        w, h = screen.get_size()
        panel = pg.Surface((300, 118), pg.SRCALPHA)
        panel.fill((0, 0, 0, 170))
        screen.blit(panel, (8, 8))
        self._text(screen, f"car {st.car} · station {st.station}", (16, 14), 22, TEXT, "topleft")
        self._text(screen, f"driver {st.driver or '-'} · {st.input}", (16, 34), 18, DIM,
                   "topleft")
        mode = st.mode or "no status"
        self._text(screen, mode.upper(), (16, 52), 44, MODE_COLOURS.get(st.mode, DIM),
                   "topleft")
        intent = {"manual": "you drive", "auto": "handing back", "none": "observing"}
        self._text(screen, intent.get(st.intent, st.intent), (170, 58), 22, TEXT, "topleft")
        dm = "deadman held" if st.deadman else "deadman released: brake"
        self._text(screen, dm + ("  · REVERSE" if st.reverse else ""), (16, 96), 18,
                   GOOD if st.deadman else CAUTION, "topleft")
        # link health, top right
        rows = [("pose age", st.pose_age_ms, 50.0, 200.0, "ms"),
                ("status age", st.status_age_ms, 250.0, 1000.0, "ms")]
        panel = pg.Surface((210, 74), pg.SRCALPHA)
        panel.fill((0, 0, 0, 170))
        screen.blit(panel, (w - 218, 8))
        for i, (name, value, ok, bad, unit) in enumerate(rows):
            colour = DIM if value is None else GOOD if value <= ok else (
                CAUTION if value <= bad else WARN)
            text = "-" if value is None else f"{value:.0f} {unit}"
            self._text(screen, f"{name}: {text}", (w - 210, 14 + 20 * i), 22, colour, "topleft")
        hz = st.command_hz
        colour = DIM if st.intent == "none" else (GOOD if hz >= 40 else CAUTION if hz >= 10
                                                  else WARN)
        self._text(screen, f"commands: {hz:.0f} Hz", (w - 210, 54), 22, colour, "topleft")
        self._speedometer(screen, st, (95, h - 80))
        self._steering(screen, st, (200, h - 30))
        for i, warning in enumerate(st.warnings[:5]):
            self._text(screen, "! " + warning, (w / 2, h - 24 - 22 * i), 22, WARN)
        if st.note:
            self._text(screen, st.note, (w / 2, 20), 22, TEXT)
        if st.prompt:
            panel = pg.Surface((w - 120, 70), pg.SRCALPHA)
            panel.fill((0, 0, 0, 200))
            screen.blit(panel, (60, h / 2 - 35))
            self._text(screen, st.prompt, (w / 2, h / 2), 28, CAUTION)

    def _speedometer(self, screen: Any, st: ViewState, c: tuple[float, float]) -> None:
        pg = self.pg
        r = 62
        pg.draw.circle(screen, (0, 0, 0), c, r + 6)
        pg.draw.circle(screen, DIM, c, r, 2)
        a0, a1 = math.radians(225), math.radians(-45)  # 0 at lower left, full at lower right
        for i in range(7):
            f = i / 6
            a = a0 + (a1 - a0) * f
            p1 = (c[0] + r * math.cos(a), c[1] - r * math.sin(a))
            p2 = (c[0] + (r - 8) * math.cos(a), c[1] - (r - 8) * math.sin(a))
            pg.draw.line(screen, DIM, p1, p2, 2)
        if st.speed is not None:
            f = min(1.0, abs(st.speed) / DIAL_MAX)
            a = a0 + (a1 - a0) * f
            tip = (c[0] + (r - 10) * math.cos(a), c[1] - (r - 10) * math.sin(a))
            pg.draw.line(screen, OWN, c, tip, 4)
        fc = min(1.0, abs(st.command_speed) / DIAL_MAX)
        a = a0 + (a1 - a0) * fc
        pg.draw.circle(screen, TEXT, (c[0] + (r - 4) * math.cos(a), c[1] - (r - 4) * math.sin(a)),
                       4)
        pg.draw.circle(screen, OWN, c, 5)
        v = st.speed
        self._text(screen, "-" if v is None else f"{v:.2f} m/s", (c[0], c[1] + 18), 22, TEXT)
        kmh = "" if v is None else f"{abs(v) * FULL_SCALE * 3.6:.0f} km/h at 1:1"
        self._text(screen, kmh, (c[0], c[1] + 33), 18, DIM)

    def _steering(self, screen: Any, st: ViewState, c: tuple[float, float]) -> None:
        pg = self.pg
        half = 90
        pg.draw.line(screen, DIM, (c[0], c[1]), (c[0] + 2 * half, c[1]), 3)
        f = max(-1.0, min(1.0, st.steer / st.max_steer)) if st.max_steer > 0 else 0.0
        x = c[0] + half - f * half  # left of centre when steering left
        pg.draw.circle(screen, OWN, (x, c[1]), 7)
        self._text(screen, f"steer {math.degrees(st.steer):+.0f}°", (c[0] + half, c[1] - 16),
                   18, DIM)

    def _text(self, surf: Any, text: str, at: tuple[float, float], size: int,
              colour: tuple[int, int, int], anchor: str = "center") -> None:
        img = self.fonts[size].render(text, True, colour)
        rect = img.get_rect(**{anchor: (round(at[0]), round(at[1]))})
        surf.blit(img, rect)


# --- geometry -------------------------------------------------------------------------
def _bounds(road: RoadMap, margin: float = 1.0) -> tuple[float, float, float, float]:
    xs, ys = [], []
    for path in road.paths.values():
        for p in _samples(path, 0.0, path.length):
            xs.append(p.x)
            ys.append(p.y)
    if not xs:
        return -5.0, -5.0, 5.0, 5.0
    return min(xs) - margin, min(ys) - margin, max(xs) + margin, max(ys) + margin


def _runs(pts: list[tuple[float, float]], keep: Callable[[float, float], bool]
          ) -> list[list[tuple[float, float]]]:
    """The stretches of a polyline whose points pass `keep` (at least two points each)."""
    out: list[list[tuple[float, float]]] = []
    cur: list[tuple[float, float]] = []
    for p in pts:
        if keep(*p):
            cur.append(p)
        elif cur:
            if len(cur) > 1:
                out.append(cur)
            cur = []
    if len(cur) > 1:
        out.append(cur)
    return out


def _samples(path: Any, s0: float, s1: float, step: float = 0.04) -> list[Any]:
    n = max(2, int((s1 - s0) / step) + 1)
    return [path.pose(s0 + (s1 - s0) * i / (n - 1)) for i in range(n)]


def _centre(pts: list[tuple[float, float]]) -> tuple[float, float]:
    return sum(p[0] for p in pts) / len(pts), sum(p[1] for p in pts) / len(pts)


def _grow(pts: list[tuple[float, float]], px: float) -> list[tuple[float, float]]:
    """The polygon pushed outwards from its centre by `px` pixels at each corner."""
    cx, cy = _centre(pts)
    out = []
    for x, y in pts:
        d = math.hypot(x - cx, y - cy)
        f = (d + px) / d if d > 0 else 1.0
        out.append((cx + (x - cx) * f, cy + (y - cy) * f))
    return out
