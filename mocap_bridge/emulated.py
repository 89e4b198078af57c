"""The `emulated` source: the emulators' ground truth (`truth/{body}`) through the emulated
camera system (`mocap_bridge.camera`).

Truth arrives whenever the emulators publish it (each at its own rate); the camera exposes on
its own clock and uses the newest truth it holds. Truth is not taken in Zenoh callbacks: at
60 bodies × 100 Hz their threads would fight the camera's thread for the GIL (and make it
miss exposures). Zenoh queues the samples without the GIL (`Link.subscribe_raw`), and the
camera's thread drains the queue right before each exposure: nothing received after an
exposure can leak into it. (So the link's receive-side fault rules do not apply to truth;
send-side rules at the emulators do.)

Truth that cannot be right is counted and dropped before it reaches the camera: a payload
that does not decode or validate (NaN, wrong types, …) or is too large, a body field that
disagrees with the key, a stamp not newer than the one held (duplicate or reordered), older
than the truth timeout, or in the future.
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING, ClassVar

import msgspec

from minicity.ratelog import RateLimitedLog
from mocap_bridge.camera import EmulatedCamera, TruthState, follow_truth
from mocap_bridge.config import BridgeConfig, SourceKind
from mocap_bridge.observation import Frame
from mocap_bridge.source import PoseSource
from schemas import codec
from schemas.keys import TRUTH
from schemas.vehicle import TruthPose

if TYPE_CHECKING:
    from minicity.link import Link

log = logging.getLogger("mocap_bridge.emulated")

_FUTURE_NS = 50_000_000  # [ns] truth stamped further ahead than this has a wrong clock
_BAD = (msgspec.DecodeError, msgspec.ValidationError, UnicodeDecodeError)

TRUTH_COUNTERS = (
    "received", "bad_payload", "oversize", "unknown", "mismatch", "duplicate", "stale", "future"
)


class EmulatedSource(PoseSource):
    kind: ClassVar[SourceKind] = "emulated"

    def __init__(self, cfg: BridgeConfig, link: Link) -> None:
        super().__init__(cfg, link)
        bodies = [b.id for b in cfg.virtual()]
        self._truth: dict[str, TruthState] = {}
        self._timeout_ns = round(cfg.emulation.truth_timeout_ms * 1e6)
        self._counts = dict.fromkeys(TRUTH_COUNTERS, 0)
        self._ratelog = RateLimitedLog(log)
        self._decoder = codec.decoder(TruthPose)
        self._max_bytes = link.config.max_payload_bytes
        self._body_of = {link.keys.key(TRUTH, body=b): b for b in bodies}
        period_ns = round(1e9 / cfg.rate_hz)
        start = -(-link.clock.now_ns() // period_ns) * period_ns  # the next grid point
        self.camera = EmulatedCamera(bodies, cfg.rate_hz, cfg.emulation, start)
        self._raw = link.subscribe_raw(link.keys.expr(TRUTH))

    def _drain(self) -> None:
        """Take every truth sample Zenoh has queued, in arrival order."""
        c = self._counts
        while (item := self._raw.poll()) is not None:
            key, payload, now = item
            body = self._body_of.get(key)
            if body is None:
                c["unknown"] += 1  # another body's truth (not ours to emulate)
                continue
            if len(payload) > self._max_bytes:
                c["oversize"] += 1
                self._ratelog.warning("oversize", "dropped %d-byte truth on %s", len(payload), key)
                continue
            try:
                msg = self._decoder.decode(payload)
            except _BAD as exc:
                c["bad_payload"] += 1
                self._ratelog.warning("bad", "dropped bad truth payload on %s: %s", key, exc)
                continue
            verdict = self._judge(body, msg, now)
            c[verdict] += 1
            if verdict != "received":
                self._ratelog.warning(verdict, "dropped %s truth for %s", verdict, body)

    def _judge(self, body: str, msg: TruthPose, now: int) -> str:
        if msg.body != body:
            return "mismatch"
        stamp = msg.header.stamp_ns
        if now - stamp > self._timeout_ns:
            return "stale"
        if stamp - now > _FUTURE_NS:
            return "future"
        held = self._truth.get(body)
        if held is not None and stamp <= held.stamp_ns:
            return "duplicate"
        self._truth[body] = follow_truth(held, msg.x, msg.y, msg.z, msg.yaw, msg.v, stamp)
        return "received"

    def next_event_ns(self) -> int | None:
        return self.camera.next_exposure_ns()

    def poll(self, now_ns: int) -> list[Frame]:
        """The frames exposed by now (each released by the shell after its latency)."""
        if now_ns < self.camera.next_exposure_ns():
            return []
        self._drain()  # the newest truth, right before the exposure
        return self.camera.expose(now_ns, self._truth)

    def counters(self) -> tuple[dict[str, int], dict[str, int]]:
        out = dict(self._counts)
        cam = self.camera
        out.update(
            exposures=cam.exposures,
            skipped=cam.skipped,
            occluded=cam.occluded,
            no_truth=cam.no_truth,
            stale_truth=cam.stale_truth,
        )
        return out, {}

    def _close(self) -> None:
        self._raw.close()
