"""What any input device says, once normalised: the same few numbers for a wheel with pedals,
a gamepad, the keyboard, so everything after the device is one code path. Pure."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

# One-shot requests from a button or key (edges, not levels).
Action = Literal["manual", "auto", "estop", "estop_release", "reverse", "quit", "screenshot",
                 "zoom_in", "zoom_out"]


@dataclass(slots=True)
class Controls:
    """One reading of the driver's controls.

    steer: −1 (full right) … +1 (full left), the sign of a counter-clockwise turn, like the
    map's curvature and the agent's steering angle. throttle, brake: 0 (released) … 1 (floored).
    deadman: held. actions: buttons pressed since the last reading.
    """

    steer: float = 0.0
    throttle: float = 0.0
    brake: float = 0.0
    deadman: bool = False
    actions: list[Action] = field(default_factory=list)
