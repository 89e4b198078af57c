"""What every pose source yields: one rigid body seen in one frame, in the world frame."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

Origin = Literal["real", "virtual"]


@dataclass(slots=True)
class Observation:
    """A body's pose in one capture frame. Position in metres, orientation a unit quaternion
    (x, y, z, w); times are Unix nanoseconds."""

    body: str  # the vehicle id (already mapped from the capture system's name)
    frame: int  # the source's frame number: consecutive frames differ by one
    capture_ns: int  # exposure time
    latency_ns: int  # exposure → available, as the system reports or the emulation chose
    x: float
    y: float
    z: float
    qx: float
    qy: float
    qz: float
    qw: float
    origin: Origin = "virtual"


@dataclass(slots=True)
class Frame:
    """One capture frame's observations and when they become available (Unix ns): a camera
    system computes poses during its latency, so a frame is known before it may be sent."""

    release_ns: int
    observations: list[Observation]
