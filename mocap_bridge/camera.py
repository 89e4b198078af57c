"""The emulated camera system: ground truth in, motion-capture frames out, as VICON delivers them.

A camera system exposes frames on a steady clock, t_k = t0 + k / rate, whatever the tracked
bodies do; so does this one. At each exposure every body's latest ground truth is carried
forward to t_k (constant speed along the heading and constant turn rate, both known from the
truth stream), Gaussian noise is added to x, y, z and yaw, and the frame becomes available
`latency` after the exposure (optionally with jitter; frames never overtake each other).

Occlusion: per body, bursts of `burst_min`…`burst_max` frames (uniform) in which the body is
not seen, starting at random so that the long-run fraction lost is `rate`; at least one frame
is seen between two bursts. An occluded body is left out of the frame — it is NOT published
with tracked=false. That is what libmotioncapture's backends do with untracked bodies (the
OptiTrack one drops bodies whose tracking-valid bit is clear), so a consumer sees an occlusion
the same way from emulation and from a real system: as a gap in the body's frame numbers,
and in the health report.

Pure: time comes in as an argument, truth as a mapping; seeded, so a run can be repeated.
"""

from __future__ import annotations

import math
import random
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass

from mocap_bridge.config import Dropouts, Emulation
from mocap_bridge.observation import Frame, Observation

_MAX_TURN_DT_S = 0.2  # [s] truth samples further apart than this give no turn rate
CATCH_UP_S = 0.05  # [s] a late caller still gets the exposures it missed within this


@dataclass(slots=True)
class TruthState:
    """A body's latest ground truth, with the turn rate estimated from the one before."""

    x: float  # [m]
    y: float  # [m]
    z: float  # [m]
    yaw: float  # [rad]
    v: float  # [m/s] along the heading
    yaw_rate: float  # [rad/s]
    stamp_ns: int


def wrap_angle(a: float) -> float:
    """`a` [rad] wrapped into [−π, π)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def follow_truth(
    prev: TruthState | None, x: float, y: float, z: float, yaw: float, v: float, stamp_ns: int
) -> TruthState:
    """The new truth state; its turn rate is the yaw change since `prev` over the time between."""
    rate = 0.0
    if prev is not None:
        dt = (stamp_ns - prev.stamp_ns) * 1e-9
        if 0.0 < dt <= _MAX_TURN_DT_S:
            rate = wrap_angle(yaw - prev.yaw) / dt
    return TruthState(x, y, z, yaw, v, rate, stamp_ns)


def predict(st: TruthState, t_ns: int) -> tuple[float, float, float, float]:
    """(x, y, z, yaw) at `t_ns`: constant speed and turn rate from the truth state (the arc is
    taken along its mean heading, exact to second order)."""
    dt = (t_ns - st.stamp_ns) * 1e-9
    turn = st.yaw_rate * dt
    heading = st.yaw + 0.5 * turn
    step = st.v * dt
    return st.x + step * math.cos(heading), st.y + step * math.sin(heading), st.z, st.yaw + turn


class Occlusion:
    """One body's occlusion bursts: `step()` once per frame says whether it is hidden."""

    def __init__(self, dropouts: Dropouts, rng: random.Random) -> None:
        self._rng = rng
        self._min = dropouts.burst_min
        self._max = dropouts.burst_max
        mean_burst = 0.5 * (dropouts.burst_min + dropouts.burst_max)
        # Visible runs last 1/p frames on average (one forced visible frame, then a burst starts
        # with probability p per frame): mean_burst / (mean_burst + 1/p) = rate.
        rate = dropouts.rate
        self._p_start = rate / (mean_burst * (1.0 - rate)) if rate > 0.0 else 0.0
        self._left = 0  # hidden frames still to come in the current burst
        self._just_ended = False

    def step(self) -> bool:
        if self._left > 0:
            self._left -= 1
            self._just_ended = self._left == 0
            return True
        if self._just_ended:
            self._just_ended = False
            return False
        if self._p_start and self._rng.random() < self._p_start:
            self._left = self._rng.randint(self._min, self._max) - 1
            self._just_ended = self._left == 0
            return True
        return False


class EmulatedCamera:
    """Frames of the listed bodies on a clock grid starting at `start_ns`.

    `expose(now_ns, truth)`, called at or after `next_exposure_ns()`, takes the exposures that
    are due and returns them as frames with their release times: the bridge prepares a frame's
    messages during its latency and sends them on release. `step(now_ns, truth)`, called at or
    after `next_event_ns()`, does the holding itself and returns the observations whose
    latency has passed, oldest first. A caller that fell behind (descheduled, say) still gets
    the exposures of the last `CATCH_UP_S`, the truth carried back to each one's exposure
    time, released late; older ones are skipped and counted (a camera would have taken them,
    but they would be stale by now).
    """

    def __init__(
        self, bodies: list[str], rate_hz: float, emulation: Emulation, start_ns: int
    ) -> None:
        self.bodies = list(bodies)
        self.period_ns = round(1e9 / rate_hz)
        self.start_ns = start_ns
        self._cfg = emulation
        self._pos_sigma = emulation.noise.position_mm * 1e-3  # [m]
        self._yaw_sigma = math.radians(emulation.noise.yaw_deg)  # [rad]
        self._latency_ns = round(emulation.latency_ms * 1e6)
        self._jitter_ns = emulation.latency_jitter_ms * 1e6
        self._truth_timeout_ns = round(emulation.truth_timeout_ms * 1e6)
        self._catch_up = max(1, int(CATCH_UP_S * rate_hz))  # [frames]
        seed = emulation.seed
        # One generator per body, seeded by name: adding a body never changes another's noise.
        self._noise = {b: random.Random(f"noise:{seed}:{b}") for b in self.bodies}
        self._occlusion = {
            b: Occlusion(emulation.dropouts, random.Random(f"occlusion:{seed}:{b}"))
            for b in self.bodies
        }
        self._latency_rng = random.Random(f"latency:{seed}")
        self._next_k = 0
        self._last_release_ns = 0
        self._pending: deque[Frame] = deque()  # exposed by `step`, not yet released
        self.exposures = 0
        self.skipped = 0  # exposures skipped because the caller was too late for them
        self.occluded = 0  # body-frames hidden by an occlusion burst
        self.no_truth = 0  # body-frames without any truth yet
        self.stale_truth = 0  # body-frames whose truth was older than the timeout

    def exposure_ns(self, k: int) -> int:
        return self.start_ns + k * self.period_ns

    def next_exposure_ns(self) -> int:
        return self.exposure_ns(self._next_k)

    def next_event_ns(self) -> int:
        due = self.exposure_ns(self._next_k)
        return min(due, self._pending[0].release_ns) if self._pending else due

    def expose(self, now_ns: int, truth: Mapping[str, TruthState]) -> list[Frame]:
        """The frames exposed since the last call (none before `next_exposure_ns()`)."""
        if now_ns < self.exposure_ns(self._next_k):
            return []
        last = (now_ns - self.start_ns) // self.period_ns
        first = max(self._next_k, last - self._catch_up + 1)
        self.skipped += first - self._next_k
        self._next_k = last + 1
        return [self._expose(k, truth) for k in range(first, last + 1)]

    def step(self, now_ns: int, truth: Mapping[str, TruthState]) -> list[Observation]:
        self._pending.extend(self.expose(now_ns, truth))
        out: list[Observation] = []
        while self._pending and self._pending[0].release_ns <= now_ns:
            out.extend(self._pending.popleft().observations)
        return out

    def _expose(self, k: int, truth: Mapping[str, TruthState]) -> Frame:
        t_ns = self.exposure_ns(k)
        latency = self._latency_ns
        if self._jitter_ns:
            latency = max(0, round(latency + self._latency_rng.gauss(0.0, self._jitter_ns)))
        release = max(t_ns + latency, self._last_release_ns)
        self._last_release_ns = release
        latency = release - t_ns
        self.exposures += 1
        frame: list[Observation] = []
        sp, sy = self._pos_sigma, self._yaw_sigma
        for body in self.bodies:
            hidden = self._occlusion[body].step()
            st = truth.get(body)
            if st is None:
                self.no_truth += 1
                continue
            if t_ns - st.stamp_ns > self._truth_timeout_ns:
                self.stale_truth += 1
                continue
            if hidden:
                self.occluded += 1
                continue
            x, y, z, yaw = predict(st, t_ns)
            g = self._noise[body].gauss
            yaw += g(0.0, sy) if sy else 0.0
            half = 0.5 * yaw
            if sp:
                x += g(0.0, sp)
                y += g(0.0, sp)
                z += g(0.0, sp)
            frame.append(
                Observation(
                    body, k, t_ns, latency, x, y, z, 0.0, 0.0, math.sin(half), math.cos(half)
                )
            )
        return Frame(release, frame)
