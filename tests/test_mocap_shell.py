"""The bridge's shell on a real link, fed by a scripted source: how a frame's poses are stamped
when they leave, and that the bookkeeping nobody waits for comes after their delivery."""

from __future__ import annotations

import time
from typing import ClassVar

import pytest

from helpers import wait_until
from minicity.link import Link
from mocap_bridge.cli import _DELIVERY_NS, _MAX_HOLD_NS, _RESTAMP_NS, BridgeShell
from mocap_bridge.config import Body, BridgeConfig, SourceKind, check
from mocap_bridge.observation import Frame, Observation
from mocap_bridge.source import PoseSource
from schemas import codec
from schemas.keys import MOCAP
from schemas.vehicle import MocapPose

pytestmark = pytest.mark.hil  # real processes, Zenoh sessions or sockets

MS = 1_000_000


class Script(PoseSource):
    """Hands over the frames the test gives it, at the next poll."""

    kind: ClassVar[SourceKind] = "emulated"

    def __init__(self, cfg: BridgeConfig) -> None:
        super().__init__(cfg, None)  # type: ignore[arg-type]
        self.frames: list[Frame] = []

    def poll(self, now_ns: int) -> list[Frame]:
        out, self.frames = self.frames, []
        return out


def _frame(release_ns: int, n: int) -> Frame:
    capture = release_ns - 5 * MS
    return Frame(release_ns, [Observation(b, n, capture, 5 * MS, 0.001 * n, 0.0, 0.0, 0, 0, 0, 1)
                              for b in ("a", "b")])


def test_poses_leave_stamped_with_their_release_or_when_they_really_left(link_env):
    cfg = check(BridgeConfig(bodies=[Body(id="a"), Body(id="b")], scene_hz=0), "test")
    source = Script(cfg)
    with Link(link_env.config, "mocap", "t") as link, Link(link_env.config, "test", "rx") as rx:
        arrivals = rx.log_arrivals(rx.keys.expr(MOCAP))
        shell = BridgeShell(cfg, link, source)
        assert all(p.wait_matched(5) for p in shell._pose.values())
        now = time.time_ns()
        # Held: prepared now, due in 20 ms; sent when the clock reaches it.
        source.frames = [_frame(now + 20 * MS, 1)]
        assert shell.step(now) == 0 and shell.next_event_ns() == now + 20 * MS
        while time.time_ns() < now + 20 * MS:
            pass
        on_time = time.time_ns()
        assert shell.step(on_time) == 2
        # Held, but sent 30 ms after its release (a late wake-up): stamped when it left.
        source.frames = [_frame(on_time + 10 * MS, 2)]
        shell.step(on_time)
        time.sleep(0.04)
        late = time.time_ns()
        assert late - on_time > _MAX_HOLD_NS
        assert shell.step(late) == 2
        # Not held (a real system's frame, due already): encoded and stamped as it leaves.
        source.frames = [_frame(late - 1 * MS, 3)]
        real = time.time_ns()
        assert shell.step(real) == 2
        # A frame's bookkeeping waits until its poses have had _DELIVERY_NS to arrive, but never
        # more than _MAX_HOLD_NS: frame 1's had waited 40 ms when frame 2 left, so both were
        # booked then; frame 3's waits.
        assert shell.core.accepted == 4
        assert shell.next_event_ns() <= time.time_ns() + _DELIVERY_NS
        time.sleep(_DELIVERY_NS / 1e9)
        shell.step(time.time_ns())
        assert shell.core.accepted == 6
        got: list[MocapPose] = []

        def arrived() -> int:
            got.extend(codec.decode(b, MocapPose) for _, b in arrivals.take())
            return len(got)

        assert wait_until(lambda: arrived() >= 6, 5)
    by_frame = {(m.frame, m.body): m.header for m in got}
    for body in ("a", "b"):
        first = by_frame[1, body]
        # Exactly its release, or (on a slow moment) when it left: never between, never before.
        assert first.stamp_ns == now + 20 * MS or first.stamp_ns - (now + 20 * MS) > _RESTAMP_NS
        assert by_frame[2, body].stamp_ns >= late
        assert by_frame[3, body].stamp_ns >= real
        assert [by_frame[k, body].seq for k in (1, 2, 3)] == [0, 1, 2]
    assert sorted(m.capture_ns for m in got if m.body == "a")[0] == now + 15 * MS
