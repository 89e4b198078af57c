"""Pose sources behind one small interface, chosen by configuration (python-can's pattern).

    emulated       ground truth from the emulators → an emulated camera system
    motioncapture  a real system through libmotioncapture (VICON, OptiTrack, Qualisys, VRPN,
                   …, or its `mock` backend), read in a process of its own
    mixed          physical bodies from the real system, virtual ones emulated (digital twin)

A source is a context manager. The shell asks it when its next timed event is due
(`next_event_ns`), lets it wait for that or for data (`wait`), and takes what is ready
(`poll`). Backends are imported only when asked for, so an emulated bridge never loads the
motioncapture library.
"""

from __future__ import annotations

import abc
import importlib
import time
from typing import TYPE_CHECKING, ClassVar

from mocap_bridge.config import BridgeConfig, SourceKind
from mocap_bridge.observation import Frame

if TYPE_CHECKING:
    from minicity.link import Link

# kind → (module, class)
BACKENDS: dict[str, tuple[str, str]] = {
    "emulated": ("mocap_bridge.emulated", "EmulatedSource"),
    "motioncapture": ("mocap_bridge.system", "SystemSource"),
    "mixed": ("mocap_bridge.mixed", "MixedSource"),
}


class PoseSource(abc.ABC):
    """Where observations come from. Subclasses implement `poll`, and `wait` if data can
    arrive between timed events."""

    kind: ClassVar[SourceKind]

    def __init__(self, cfg: BridgeConfig, link: Link) -> None:
        self.cfg = cfg
        self._closed = False

    @property
    def connected(self) -> bool:
        """Whether frames are coming from where they should (a real system: its reader)."""
        return True

    def next_event_ns(self) -> int | None:
        """When the source next has something due by the clock (None: only when data comes)."""
        return None

    def wait(self, deadline_ns: int) -> None:
        """Return at `deadline_ns`, or earlier when data has arrived."""
        delay = (deadline_ns - time.time_ns()) * 1e-9
        if delay > 0:
            time.sleep(delay)

    @abc.abstractmethod
    def poll(self, now_ns: int) -> list[Frame]:
        """The frames known by `now_ns`, oldest first; each is sent at its release time."""

    def counters(self) -> tuple[dict[str, int], dict[str, int]]:
        """(truth counters, real-system counters) for the health report."""
        return {}, {}

    def _close(self) -> None:  # noqa: B027 - an optional hook, like python-can's shutdown
        """Release the backend's resources (called once)."""

    def close(self) -> None:
        """Safe to call twice."""
        if not self._closed:
            self._closed = True
            self._close()

    def __enter__(self) -> PoseSource:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def open_source(cfg: BridgeConfig, link: Link) -> PoseSource:
    """The source `cfg.source` names, its module imported now."""
    module_name, class_name = BACKENDS[cfg.source]
    cls: type[PoseSource] = getattr(importlib.import_module(module_name), class_name)
    return cls(cfg, link)
