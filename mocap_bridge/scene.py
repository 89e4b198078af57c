"""The scene: every body's newest accepted pose in one message, with its speed over the last
scene period, at a low rate (20 Hz) — what each car's emergency brake looks at."""

from __future__ import annotations

import math

from minicity.geometry import quaternion_yaw
from mocap_bridge.observation import Observation
from schemas.header import Header
from schemas.vehicle import BodyState, MocapScene

NS = 1_000_000_000
MAX_SPEED_DT_S = 0.5  # [s] positions further apart in time give no speed


class SceneBuilder:
    """Takes every accepted observation; `message()` is the scene of the newest ones."""

    def __init__(self) -> None:
        self.latest: dict[str, Observation] = {}
        self._sent: dict[str, BodyState] = {}

    def add(self, obs: Observation) -> None:
        self.latest[obs.body] = obs

    def message(self, header: Header) -> MocapScene:
        bodies = []
        for o in self.latest.values():
            prev = self._sent.get(o.body)
            v = 0.0
            if prev is not None and 0 < o.capture_ns - prev.capture_ns <= MAX_SPEED_DT_S * NS:
                v = math.hypot(o.x - prev.x, o.y - prev.y) / ((o.capture_ns - prev.capture_ns) / NS)
            elif prev is not None and o.capture_ns == prev.capture_ns:
                v = prev.v  # no new frame of it since: as it was
            b = BodyState(o.body, o.capture_ns, o.x, o.y, quaternion_yaw(o.qx, o.qy, o.qz, o.qw), v)
            self._sent[o.body] = b
            bodies.append(b)
        return MocapScene(header, bodies)
