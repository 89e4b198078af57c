"""The calibration step: find which axis is which and record its centre, extremes and noise,
by asking the driver to move one control at a time. Pure: fed raw device samples.

Steps, each ended by the control coming back to rest (or a timeout):
1. rest — hands and feet off for `rest_s`: every axis's rest value and noise;
2. steer — full left, then full right, then back: the axis that moved most, left first;
3. throttle — floor it, release: the axis that moved most (steering excluded);
4. brake — the same, optional (a timeout means no brake pedal);
5. deadman — press and hold the deadman button, or a pedal past half (optional: keeps the
   mapping's deadman on a timeout).
The result is a `Mapping` (buttons, device, limits taken from the base mapping).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import msgspec

from driver_station.mapping import DeadmanInput, Mapping, PedalAxis, SteerAxis

Step = Literal["rest", "steer", "throttle", "brake", "deadman", "done", "failed"]

PROMPTS: dict[Step, str] = {
    "rest": "Calibration: hands off the wheel, feet off the pedals …",
    "steer": "Turn the wheel fully LEFT, then fully RIGHT, then back to centre",
    "throttle": "Press the THROTTLE pedal fully, then release it",
    "brake": "Press the BRAKE pedal fully, then release it (wait to skip: no brake pedal)",
    "deadman": "Press and hold the DEADMAN button or pedal (wait to skip: keep the mapping's)",
    "done": "Calibration done",
    "failed": "Calibration failed",
}

MOVED = 0.5  # [raw units] an excursion this large identifies the axis being moved
BACK = 0.1  # [raw units] within this of rest the control has come back
SETTLE_S = 0.3  # [s] it must stay back this long
MIN_DEAD_ZONE = 0.02  # fraction of range
NOISE_SIGMAS = 4.0  # dead zone = this many noise standard deviations (of the range)


@dataclass(slots=True)
class Calibration:
    base: Mapping
    rest_s: float = 2.0  # [s]
    step_timeout_s: float = 15.0  # [s]
    step: Step = "rest"
    reason: str = ""  # why it failed
    _t0: float | None = None  # when the current step started
    _samples: list[list[float]] = field(default_factory=list)
    _rest: list[float] = field(default_factory=list)
    _noise: list[float] = field(default_factory=list)
    _lo: list[float] = field(default_factory=list)
    _hi: list[float] = field(default_factory=list)
    _first: dict[int, float] = field(default_factory=dict)  # axis → sign of first excursion
    _back_since: float | None = None
    _used: set[int] = field(default_factory=set)
    _steer: SteerAxis | None = None
    _throttle: PedalAxis | None = None
    _brake: PedalAxis | None = None
    _deadman: DeadmanInput | None = None

    @property
    def prompt(self) -> str:
        return PROMPTS[self.step] + (f": {self.reason}" if self.reason else "")

    @property
    def finished(self) -> bool:
        return self.step in ("done", "failed")

    def feed(self, t: float, axes: list[float], buttons: list[bool]) -> None:
        """One sample at time t [s] of every axis (raw, −1 … 1) and button."""
        if self.finished:
            return
        if self._t0 is None:
            self._t0 = t
        if self.step == "rest":
            self._samples.append(list(axes))
            if t - self._t0 >= self.rest_s and len(self._samples) >= 5:
                self._finish_rest()
                self._next("steer", t)
            return
        if self.step == "deadman":
            pressed = [i for i, b in enumerate(buttons) if b]
            if pressed:
                self._deadman = DeadmanInput(button=pressed[0])
                self._next("done", t)
                return
        n = min(len(axes), len(self._rest))
        for i in range(n):
            self._lo[i] = min(self._lo[i], axes[i])
            self._hi[i] = max(self._hi[i], axes[i])
            d = axes[i] - self._rest[i]
            if i not in self._first and abs(d) >= MOVED:
                self._first[i] = math.copysign(1.0, d)
        axis = self._moving_axis()
        timed_out = t - self._t0 >= self.step_timeout_s
        if axis is None:
            if timed_out:
                self._timeout(t)
            return
        if self.step == "deadman":
            a = self._pedal(axis)
            self._deadman = DeadmanInput(pedal=a)
            self._next("done", t)
            return
        wanted = 2 if self.step == "steer" else 1
        if self._directions(axis) < wanted:
            if timed_out:
                self._timeout(t)
            return
        if abs(axes[axis] - self._rest[axis]) <= BACK:
            self._back_since = self._back_since if self._back_since is not None else t
            if t - self._back_since >= SETTLE_S:
                self._complete(axis, t)
        else:
            self._back_since = None

    def result(self) -> Mapping:
        """The calibrated mapping (after `finished` and step == "done")."""
        if self.step != "done" or self._steer is None or self._throttle is None:
            raise ValueError(f"calibration not complete ({self.step})")
        return msgspec.structs.replace(
            self.base, steer=self._steer, throttle=self._throttle, brake=self._brake,
            deadman=self._deadman or self.base.deadman)

    # --- steps ------------------------------------------------------------------------
    def _finish_rest(self) -> None:
        n = min(len(s) for s in self._samples)
        cols = [[s[i] for s in self._samples] for i in range(n)]
        self._rest = [sum(c) / len(c) for c in cols]
        self._noise = [math.sqrt(sum((v - m) ** 2 for v in c) / len(c))
                       for c, m in zip(cols, self._rest, strict=True)]

    def _next(self, step: Step, t: float) -> None:
        self.step = step
        self._t0 = t
        self._lo = list(self._rest)
        self._hi = list(self._rest)
        self._first = {}
        self._back_since = None

    def _moving_axis(self) -> int | None:
        """The unused axis with the largest excursion beyond MOVED, if any."""
        best, best_span = None, MOVED
        for i in range(len(self._rest)):
            if i in self._used:
                continue
            span = max(self._hi[i] - self._rest[i], self._rest[i] - self._lo[i])
            if span >= best_span:
                best, best_span = i, span
        return best

    def _directions(self, axis: int) -> int:
        r = self._rest[axis]
        return int(self._hi[axis] - r >= MOVED) + int(r - self._lo[axis] >= MOVED)

    def _dead_zone(self, axis: int, span: float) -> float:
        dz = NOISE_SIGMAS * self._noise[axis] / span if span > 0 else MIN_DEAD_ZONE
        return round(min(0.3, max(MIN_DEAD_ZONE, dz)), 4)

    def _pedal(self, axis: int) -> PedalAxis:
        r = self._rest[axis]
        full = self._hi[axis] if self._hi[axis] - r >= r - self._lo[axis] else self._lo[axis]
        return PedalAxis(axis=axis, rest=round(r, 4), full=round(full, 4),
                         dead_zone=self._dead_zone(axis, abs(full - r)))

    def _complete(self, axis: int, t: float) -> None:
        self._used.add(axis)
        if self.step == "steer":
            r = self._rest[axis]
            first = self._first.get(axis, -1.0)  # the driver turned left first
            left, right = (self._hi[axis], self._lo[axis]) if first > 0 else (
                self._lo[axis], self._hi[axis])
            self._steer = SteerAxis(axis=axis, left=round(left, 4), centre=round(r, 4),
                                    right=round(right, 4),
                                    dead_zone=self._dead_zone(axis, min(abs(left - r),
                                                                        abs(right - r))))
            self._next("throttle", t)
        elif self.step == "throttle":
            self._throttle = self._pedal(axis)
            self._next("brake", t)
        elif self.step == "brake":
            self._brake = self._pedal(axis)
            self._next("deadman", t)

    def _timeout(self, t: float) -> None:
        if self.step == "brake":
            self._brake = None
            self._next("deadman", t)
        elif self.step == "deadman":
            self._next("done", t)
        else:
            self.reason = f"no control moved for the {self.step} step in " \
                          f"{self.step_timeout_s:.0f} s"
            self.step = "failed"
