"""When the onboard agent steps: the one rule its shell follows in `hil` and `sim` alike.

A fresh pose steps the car once at least ¾ of a period has passed since the last step (at
100 Hz mocap and 50 Hz control: every other pose); without one, the car steps at 1½ periods
(its watchdogs still act). A step is on time if it comes at most 1¼ periods after the one
before.
"""

from __future__ import annotations

from dataclasses import dataclass

CONTROL_HZ = 50.0  # the agent's control rate unless told (`minicity agent --rate`)


@dataclass(frozen=True, slots=True)
class StepRule:
    period_ns: int

    def on_pose(self, now_ns: int, last_ns: int) -> bool:
        """A fresh pose at `now_ns` steps the car."""
        return now_ns - last_ns >= self.period_ns * 3 // 4

    def deadline(self, last_ns: int, start_ns: int) -> int:
        """When the car steps without a pose (`last_ns` 0: no step yet since `start_ns`)."""
        return last_ns + self.period_ns * 3 // 2 if last_ns else start_ns + self.period_ns

    def on_time(self, now_ns: int, last_ns: int) -> bool:
        return not last_ns or now_ns - last_ns <= self.period_ns * 5 // 4
