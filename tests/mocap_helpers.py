"""What the mocap bridge tests share: a config file, a collector of everything the bridge
publishes, and the gaps in a frame sequence."""

from __future__ import annotations

import threading
import time
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path

from minicity.link import Link
from schemas.keys import MOCAP, MOCAP_HEALTH, VIZ_POSE, VIZ_TF
from schemas.mocap import MocapHealth
from schemas.vehicle import MocapPose


def write(tmp_path: Path, text: str) -> str:
    """A bridge config file in the test's directory; its path."""
    path = tmp_path / "mocap.yaml"
    path.write_text(text)
    return str(path)


class Collector:
    """Everything the bridge publishes, with receipt times (filled from Zenoh's threads)."""

    def __init__(self, link: Link) -> None:
        self.lock = threading.Lock()
        self.poses: dict[str, list[tuple[int, MocapPose]]] = defaultdict(list)
        self.viz: list[object] = []
        self.health: list[MocapHealth] = []
        link.subscribe(MOCAP, self._pose)
        link.subscribe(VIZ_POSE, self._append(self.viz))
        link.subscribe(VIZ_TF, self._append(self.viz))
        link.subscribe(MOCAP_HEALTH, self._append(self.health))

    def _pose(self, m: MocapPose) -> None:
        now = time.time_ns()
        with self.lock:
            self.poses[m.body].append((now, m))

    def _append(self, into: list) -> Callable[[object], None]:
        def add(m: object) -> None:
            with self.lock:
                into.append(m)

        return add


def gaps(frames: list[int]) -> list[int]:
    """The lengths of the runs missing from an ascending frame sequence."""
    return [b - a - 1 for a, b in zip(frames, frames[1:], strict=False) if b - a > 1]
