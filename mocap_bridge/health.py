"""Per-body stream health: rate, age and dropouts of what the bridge published.

The mainframe's safety monitor reads these (stale pose → controlled stop), and the bridge
warns when a body's rate leaves the band around nominal (80–120 % by default). A dropout is
a frame number missing from a body's published stream, whatever the cause (occlusion,
plausibility refusal, a lost packet upstream); `gap` is the run missing right now, estimated
from the time since the last frame. Pure: time is an argument.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

from mocap_bridge.config import Health
from mocap_bridge.observation import Observation, Origin
from schemas.mocap import BodyHealth, BodyStatus


@dataclass(slots=True)
class BodyMonitor:
    origin: Origin
    nominal_hz: float
    published_ns: deque[int] = field(default_factory=deque)  # publish times within the window
    first_ns: int = 0
    last_frame: int = -1
    last_capture_ns: int = 0
    last_latency_ns: int = 0
    frames: int = 0
    dropouts: int = 0  # completed gaps only; the open one is added in the report
    bursts: int = 0
    rejected: int = 0
    status: BodyStatus = "waiting"


class HealthMonitor:
    """Follows every body's published frames; `report(now_ns)` says how each is doing."""

    def __init__(self, bodies: dict[str, tuple[Origin, float]], cfg: Health) -> None:
        self._cfg = cfg
        self._window_ns = round(cfg.window_s * 1e9)
        self._lost_ns = round(cfg.lost_ms * 1e6)
        self.bodies = {b: BodyMonitor(origin, hz) for b, (origin, hz) in bodies.items()}

    def published(self, obs: Observation, now_ns: int) -> None:
        m = self.bodies[obs.body]
        if m.frames == 0:
            m.first_ns = now_ns
        elif obs.frame > m.last_frame + 1:
            m.dropouts += obs.frame - m.last_frame - 1
            m.bursts += 1
        m.frames += 1
        m.last_frame = obs.frame
        m.last_capture_ns = obs.capture_ns
        m.last_latency_ns = obs.latency_ns
        times = m.published_ns
        times.append(now_ns)
        horizon = now_ns - self._window_ns
        while times[0] <= horizon:
            times.popleft()

    def rejected(self, body: str) -> None:
        self.bodies[body].rejected += 1

    def _rate(self, m: BodyMonitor, now_ns: int) -> float:
        times = m.published_ns
        horizon = now_ns - self._window_ns
        while times and times[0] <= horizon:
            times.popleft()
        if now_ns - m.first_ns >= self._window_ns:
            return len(times) * 1e9 / self._window_ns
        if len(times) < 2 or times[-1] == times[0]:
            return 0.0  # too early to tell
        return (len(times) - 1) * 1e9 / (times[-1] - times[0])

    def _status(self, m: BodyMonitor, rate: float, age_ns: int, now_ns: int) -> BodyStatus:
        if m.frames == 0:
            return "waiting"
        if age_ns > self._lost_ns:
            return "lost"
        if now_ns - m.first_ns < self._window_ns:
            return "ok"  # the first window is not full yet
        lo, hi = self._cfg.band
        if rate < lo * m.nominal_hz:
            return "low_rate"
        if rate > hi * m.nominal_hz:
            return "high_rate"
        return "ok"

    def report(self, now_ns: int) -> tuple[list[BodyHealth], list[tuple[str, str, str]]]:
        """Every body's health, and the (body, old, new) status changes since the last report."""
        out: list[BodyHealth] = []
        changes: list[tuple[str, str, str]] = []
        for body, m in self.bodies.items():
            rate = self._rate(m, now_ns)
            age_ns = now_ns - m.last_capture_ns if m.frames else 0
            gap = 0
            if m.frames:
                period_ns = 1e9 / m.nominal_hz
                gap = max(0, int((age_ns - m.last_latency_ns) / period_ns - 0.5))
            status = self._status(m, rate, age_ns, now_ns)
            if status != m.status:
                changes.append((body, m.status, status))
                m.status = status
            out.append(
                BodyHealth(
                    body=body,
                    origin=m.origin,
                    status=status,
                    rate_hz=round(rate, 2),
                    nominal_hz=m.nominal_hz,
                    age_ms=round(max(0, age_ns) / 1e6, 3),
                    frames=m.frames,
                    dropouts=m.dropouts + gap,
                    bursts=m.bursts + (1 if gap else 0),
                    gap=gap,
                    rejected=m.rejected,
                )
            )
        return out, changes
