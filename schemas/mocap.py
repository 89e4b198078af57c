"""Messages of the motion-capture bridge beyond the poses themselves: its health report.

The mainframe's safety monitor reads `MocapHealth` to tell a healthy pose stream from a
starving one (rate, age and dropouts per body) without subscribing to every pose.
"""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from schemas.header import Header, Ident, NonNeg

Count = Annotated[int, msgspec.Meta(ge=0)]

# ok: rate within the band; low_rate / high_rate: outside 80–120 % of nominal (by default);
# lost: no frame for longer than the bridge's lost timeout; waiting: never seen yet.
BodyStatus = Literal["ok", "low_rate", "high_rate", "lost", "waiting"]


class BodyHealth(msgspec.Struct):
    """One rigid body's stream as the bridge published it."""

    body: Ident
    origin: Literal["real", "virtual"]
    status: BodyStatus
    rate_hz: NonNeg  # published frames per second over the monitor's window
    nominal_hz: NonNeg
    age_ms: NonNeg  # now − capture time of the last published frame (0 before the first)
    frames: Count  # published
    dropouts: Count  # frames missing from the stream (occluded, rejected, or lost) since start
    bursts: Count  # runs of consecutive missing frames
    gap: Count  # frames missing right now (since the last published one)
    rejected: Count  # frames the plausibility check refused


class MocapHealth(msgspec.Struct):
    """What a bridge published, per body, and what it refused and why (since it started)."""

    header: Header
    source: Literal["emulated", "motioncapture", "mixed"]
    connected: bool  # the real system is delivering frames (always true for emulation)
    bodies: list[BodyHealth]
    rejected: dict[str, Count] = {}  # plausibility refusals by reason (nan, jump, stale, …)
    truth: dict[str, Count] = {}  # emulation input: bad payloads, unknown bodies, stale truth, …
    system: dict[str, Count] = {}  # real input: frames, unknown names, reader restarts, …
