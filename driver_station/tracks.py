"""Every body the station sees: its own car from its mocap poses (where it is, where it points,
how fast it goes from its displacement over a short window, as the poses carry no speed), the
others from the mocap scene (which carries their speed). Pure."""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

NS = 1_000_000_000
SPEED_WINDOW_NS = 120_000_000  # [ns] speed from the displacement over about this long
HISTORY = 32  # poses kept per body (0.3 s at 100 Hz)


@dataclass(slots=True)
class BodyState:
    body: str
    t_ns: int  # capture time of the last pose
    rx_ns: int  # when it arrived
    x: float  # [m] rear axle (cars)
    y: float
    yaw: float  # [rad]
    v: float = 0.0  # [m/s] along the heading (negative: reversing)


def car_id(body: str) -> str | None:
    """The vehicle id of a car body (`car7` → `7`), None for anything else (drones, …)."""
    return body[3:] if body.startswith("car") and len(body) > 3 else None


@dataclass(slots=True)
class Tracks:
    bodies: dict[str, BodyState] = field(default_factory=dict)
    _history: dict[str, deque[tuple[int, float, float]]] = field(default_factory=dict)

    def on_pose(self, body: str, t_ns: int, x: float, y: float, yaw: float, rx_ns: int) -> None:
        """A pose; older than the last one of the body (reordered) is ignored."""
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(yaw)):
            return
        last = self.bodies.get(body)
        if last is not None and t_ns <= last.t_ns:
            return
        hist = self._history.setdefault(body, deque(maxlen=HISTORY))
        hist.append((t_ns, x, y))
        v = 0.0
        for t0, x0, y0 in hist:
            if t_ns - t0 <= SPEED_WINDOW_NS:
                dt = (t_ns - t0) / NS
                if dt > 0.02:
                    dx, dy = x - x0, y - y0
                    v = (dx * math.cos(yaw) + dy * math.sin(yaw)) / dt
                break
        self.bodies[body] = BodyState(body, t_ns, rx_ns, x, y, yaw, v)

    def on_state(self, body: str, t_ns: int, x: float, y: float, yaw: float, v: float,
                 rx_ns: int) -> None:
        """A body as the mocap scene gives it, speed included; an older one is ignored."""
        if not all(math.isfinite(f) for f in (x, y, yaw, v)):
            return
        last = self.bodies.get(body)
        if last is not None and t_ns <= last.t_ns:
            return
        self.bodies[body] = BodyState(body, t_ns, rx_ns, x, y, yaw, v)

    def get(self, body: str) -> BodyState | None:
        return self.bodies.get(body)

    def fresh(self, now_ns: int, max_age_ns: int) -> list[BodyState]:
        """Bodies whose last pose is at most `max_age_ns` old."""
        return [b for b in self.bodies.values() if now_ns - b.t_ns <= max_age_ns]
