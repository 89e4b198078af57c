"""Messages on the data path of a car: poses, references, status, manual commands, e-stop."""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from schemas.header import Header, Ident, NonNeg, Real, TimeNs


class TruthPose(msgspec.Struct):
    """Ground truth of an emulated body (the emulator's physics), for mocap emulation and safety.

    Position as `x`, `y`, `z` in metres in the world frame; yaw in rad, counter-clockwise from +x.
    """

    header: Header
    body: Ident
    x: Real
    y: Real
    yaw: Real
    v: Real = 0.0  # [m/s] speed along the heading
    z: Real = 0.0


class MocapPose(msgspec.Struct):
    """One rigid body in one motion-capture frame."""

    header: Header
    body: Ident
    frame: Annotated[int, msgspec.Meta(ge=0)]  # the capture system's frame number
    capture_ns: TimeNs  # when the cameras exposed this frame
    x: Real
    y: Real
    z: Real
    qx: Real
    qy: Real
    qz: Real
    qw: Real
    tracked: bool = True  # false while occluded (pose is the last known one)
    origin: Literal["real", "virtual"] = "virtual"  # physical body or digital-twin emulation
    latency_ns: TimeNs = 0  # exposure → pose available, as the capture system reports or emulates


class BodyState(msgspec.Struct, array_like=True):
    """One body in a scene: where it was at its capture time (compact: many per message)."""

    body: Ident
    capture_ns: TimeNs
    x: Real
    y: Real
    yaw: Real
    v: Real = 0.0  # [m/s] speed over the last scene period (0: first seen)


class MocapScene(msgspec.Struct):
    """Every tracked body at once, at a low rate (20 Hz): what a car's automatic emergency
    braking looks at, independent of the mainframe and of the V2I link."""

    header: Header
    bodies: Annotated[list[BodyState], msgspec.Meta(max_length=1000)]


class TrajectoryRef(msgspec.Struct, tag="trajectory"):
    """Follow s(t) = s0 + a τ³ + b τ² + c τ + d along `path`, τ = (t − t0_ns) / 1e9 s."""

    header: Header
    valid_from_ns: TimeNs  # not to be applied before (CPM Lab's "valid after" rule)
    valid_until_ns: TimeNs  # stale after: the car stops along the path
    path: Ident
    s0: Real  # [m] arc length along the path at τ = 0
    t0_ns: TimeNs
    tf_ns: TimeNs
    a: Real
    b: Real
    c: Real
    d: Real


class SpeedRef(msgspec.Struct, tag="speed"):
    """Cruise along `path` at `speed` (IDM and baselines compute this each step)."""

    header: Header
    valid_from_ns: TimeNs
    valid_until_ns: TimeNs
    path: Ident
    speed: NonNeg  # [m/s]
    accel: Real = 0.0  # [m/s²] feed-forward


class FollowRef(msgspec.Struct, tag="follow"):
    """Follow `leader` along `path` at a time headway (a platoon): the car's own
    cooperative car-following law on the gap it measures and the leader's V2V state."""

    header: Header
    valid_from_ns: TimeNs
    valid_until_ns: TimeNs
    path: Ident
    leader: Ident  # the car ahead, whose V2V state it listens to
    headway_s: Annotated[float, msgspec.Meta(ge=0.1, le=5.0)]  # [s] time gap at speed
    standstill_m: NonNeg  # [m] body gap at rest
    speed: NonNeg  # [m/s] the most it drives (its desired speed on a free road)


class StopRef(msgspec.Struct, tag="stop"):
    """Stop along `path`, at `stop_s` if given, else as soon as comfortably possible."""

    header: Header
    valid_from_ns: TimeNs
    path: Ident
    stop_s: Real | None = None
    reason: str = ""


Reference = TrajectoryRef | SpeedRef | FollowRef | StopRef


class V2VState(msgspec.Struct):
    """A car's own state for the cars around it (V2V, at 20 Hz): what a follower's
    cooperative law feeds forward — the acceleration it commands, before its car shows it."""

    header: Header
    car: Ident
    path: str
    s: Real  # [m] rear axle along its path
    v: NonNeg  # [m/s] over the ground
    a: Real  # [m/s²] the acceleration it commands now

Mode = Literal["idle", "auto", "manual", "stopping", "estop", "fault"]
# How imperfect an emulated car is: `ideal` or as the lab's real ones (docs/car_model.md).
CarModel = Literal["ideal", "lab"]


class VehicleStatus(msgspec.Struct):
    """A car agent's state at 10 Hz."""

    header: Header
    car: Ident
    mode: Mode
    path: str
    s: Real  # [m]
    v: Real  # [m/s]
    lateral_error: Real  # [m]
    longitudinal_error: Real  # [m]
    faults: list[str] = []
    can_rx: int = 0
    can_tx: int = 0
    can_errors: int = 0


class ManualCommand(msgspec.Struct):
    """A driver station's command to its car, at 50 Hz."""

    header: Header
    car: Ident
    station: Ident
    speed: Real  # [m/s] requested speed (negative: reverse)
    steer: Real  # [rad] requested front-wheel angle
    deadman: bool  # released → brake
    request: Literal["none", "manual", "auto"] = "none"  # hand-over requests


class EStop(msgspec.Struct):
    """Emergency stop for every car (engaged) or its release."""

    header: Header
    engaged: bool
    reason: str = ""
