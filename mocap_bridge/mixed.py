"""The `mixed` source, the digital twin: physical bodies from the real system, virtual bodies
from emulated truth, merged into one stream. Each observation keeps its origin (`real` or
`virtual`); nothing downstream needs to know more than that flag."""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar

from mocap_bridge.config import BridgeConfig, SourceKind
from mocap_bridge.emulated import EmulatedSource
from mocap_bridge.observation import Frame
from mocap_bridge.source import PoseSource
from mocap_bridge.system import SystemSource

if TYPE_CHECKING:
    from minicity.link import Link


class MixedSource(PoseSource):
    kind: ClassVar[SourceKind] = "mixed"

    def __init__(self, cfg: BridgeConfig, link: Link) -> None:
        super().__init__(cfg, link)
        self.virtual = EmulatedSource(cfg, link)
        try:
            self.real = SystemSource(cfg, link)
        except BaseException:
            self.virtual.close()
            raise

    @property
    def connected(self) -> bool:
        return self.real.connected

    def next_event_ns(self) -> int | None:
        times = [t for t in (self.virtual.next_event_ns(), self.real.next_event_ns()) if t]
        return min(times) if times else None

    def wait(self, deadline_ns: int) -> None:
        """Real frames arrive any time: wait on them, up to the emulated camera's next event."""
        self.real.wait(deadline_ns)

    def poll(self, now_ns: int) -> list[Frame]:
        return self.real.poll(now_ns) + self.virtual.poll(now_ns)

    def counters(self) -> tuple[dict[str, int], dict[str, int]]:
        return self.virtual.counters()[0], self.real.counters()[1]

    def _close(self) -> None:
        self.real.close()
        self.virtual.close()
