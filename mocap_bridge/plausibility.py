"""Plausibility: which frames a consumer may trust, per body.

A frame is refused when any number is not finite (`nan`), its quaternion is far from unit
length (`quaternion`), it was captured too long ago (`stale`) or in the future (`future`: a
wrong clock), it is not newer than the last accepted one (`duplicate`: repeated or out of
order), or the body moved further than its top speed allows over the time since the last
accepted frame, plus a margin for noise (`jump`: a swapped label, a reflection, a glitch).

A body that really was moved (carried to another spot, or re-acquired after a long gap) would
otherwise stay refused: after `relock_frames` consecutive refused frames that agree with each
other, the filter re-locks onto the new track (counted in `relocks`). Pure; no I/O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from mocap_bridge.config import Plausibility
from mocap_bridge.observation import Observation

REASONS = ("nan", "quaternion", "stale", "future", "duplicate", "jump")


@dataclass(slots=True)
class _Fix:
    frame: int
    capture_ns: int
    x: float
    y: float
    z: float


@dataclass(slots=True)
class _Track:
    last: _Fix
    candidate: _Fix | None = None
    agreeing: int = 0  # consecutive refused frames consistent with `candidate`


def _fix(obs: Observation) -> _Fix:
    return _Fix(obs.frame, obs.capture_ns, obs.x, obs.y, obs.z)


class PlausibilityCheck:
    """`check(obs, now_ns)` → None if the frame is plausible, else the reason it is not."""

    def __init__(self, cfg: Plausibility, max_speed: dict[str, float]) -> None:
        self._cfg = cfg
        self._max_speed = dict(max_speed)  # [m/s] per body
        self._max_age_ns = round(cfg.max_age_ms * 1e6)
        self._future_ns = round(cfg.future_ms * 1e6)
        self._tracks: dict[str, _Track] = {}
        self.counts: dict[str, int] = dict.fromkeys(REASONS, 0)
        self.relocks = 0

    def _reach(self, body: str, a: _Fix, obs: Observation) -> bool:
        """Whether the body can have gone from `a` to `obs` in the time between."""
        dt = (obs.capture_ns - a.capture_ns) * 1e-9
        reach = self._max_speed.get(body, 0.0) * dt + self._cfg.margin_m
        dx, dy, dz = obs.x - a.x, obs.y - a.y, obs.z - a.z
        return dx * dx + dy * dy + dz * dz <= reach * reach

    def check(self, obs: Observation, now_ns: int) -> str | None:
        reason = self._reason(obs, now_ns)
        if reason is not None:
            self.counts[reason] += 1
        return reason

    def _reason(self, obs: Observation, now_ns: int) -> str | None:
        x, y, z, qx, qy, qz, qw = obs.x, obs.y, obs.z, obs.qx, obs.qy, obs.qz, obs.qw
        # One test for seven: a sum is finite only if every term is (|values| ≪ 1e308).
        if not math.isfinite(x + y + z + qx + qy + qz + qw):
            return "nan"
        norm = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
        if abs(norm - 1.0) > self._cfg.quaternion_tolerance:
            return "quaternion"
        if now_ns - obs.capture_ns > self._max_age_ns:
            return "stale"
        if obs.capture_ns - now_ns > self._future_ns:
            return "future"
        track = self._tracks.get(obs.body)
        if track is None:
            self._tracks[obs.body] = _Track(_fix(obs))
            return None
        last = track.last
        if obs.frame <= last.frame or obs.capture_ns <= last.capture_ns:
            return "duplicate"
        if self._reach(obs.body, last, obs):
            track.last = _fix(obs)
            track.candidate = None
            track.agreeing = 0
            return None
        cand = track.candidate
        if cand is not None and obs.capture_ns > cand.capture_ns and self._reach(
            obs.body, cand, obs
        ):
            track.agreeing += 1
        else:
            track.agreeing = 1
        track.candidate = _fix(obs)
        if track.agreeing >= self._cfg.relock_frames:
            track.last = track.candidate
            track.candidate = None
            track.agreeing = 0
            self.relocks += 1
            return None
        return "jump"
