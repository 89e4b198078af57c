"""Shared statistics: of measurements (latencies, timings) for reports and benchmarks, and
the emulators' noise."""

from __future__ import annotations

import random

import numpy as np


class Normals:
    """Standard normals from one seeded stream, drawn from numpy in blocks: one at a time,
    `random.gauss` was 3 % of a 50-car city (the bodies take two a physics step, 250 steps a
    second, for every car). Seeded from `rng` at the first draw."""

    __slots__ = ("_rng", "_gen", "_left")

    def __init__(self, rng: random.Random) -> None:
        self._rng = rng
        self._gen: np.random.Generator | None = None
        self._left: list[float] = []  # drawn ahead, taken from the end

    def __call__(self) -> float:
        if not self._left:
            if self._gen is None:
                self._gen = np.random.default_rng(self._rng.getrandbits(64))
            self._left = self._gen.standard_normal(1024).tolist()
        return self._left.pop()


def percentile(sorted_values: list[float], q: float) -> float:
    """Nearest-rank percentile of an ascending list (0.0 for an empty one)."""
    if not sorted_values:
        return 0.0
    i = min(len(sorted_values) - 1, max(0, round(q * (len(sorted_values) - 1))))
    return sorted_values[i]
