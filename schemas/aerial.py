"""Messages of the aerial agents: high-level drone commands, their outcomes, drone status.

A command goes to one drone on `drone/{drone}/command`; the drone's aerial agent answers every
change of a command's fate on `drone/{drone}/result`: `accepted` or `refused` (with the
reason) at once, then `completed`, `failed` (with the reason) or `canceled` (a later command
took over). Positions are in the world frame: x, y in metres, z the height above the floor,
yaw in rad counter-clockwise from +x (the agent maps them to the autopilot's local NED frame).
"""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from schemas.header import Header, Ident, NonNeg, Real, TimeNs

Height = Annotated[float, msgspec.Meta(ge=0.0, le=100.0)]  # [m] above the floor


class TakeOff(msgspec.Struct, tag="takeoff"):
    """Switch to GUIDED, arm, and climb straight up to `height`."""

    header: Header
    id: Ident  # the caller's name for this command; results carry it
    height: Height = 1.0  # [m]


class GoTo(msgspec.Struct, tag="goto"):
    """Fly to (x, y, z) and hold there; completed once within `tolerance` and nearly still."""

    header: Header
    id: Ident
    x: Real  # [m]
    y: Real  # [m]
    z: Height  # [m]
    yaw: Real | None = None  # [rad] heading to take (None: keep the current one)
    tolerance: NonNeg = 0.03  # [m]


class Follow(msgspec.Struct, tag="follow"):
    """Track a mocap body (`mocap/{body}`, e.g. a car) at an offset in the world frame."""

    header: Header
    id: Ident
    body: Ident
    dx: Real = 0.0  # [m]
    dy: Real = 0.0  # [m]
    dz: Real = 0.5  # [m] above the body
    duration_s: NonNeg = 0.0  # then completed; 0: until another command takes over


class Land(msgspec.Struct, tag="land"):
    """Land on a pad at (x, y) (fly there first at the current height), or here if None."""

    header: Header
    id: Ident
    x: Real | None = None  # [m]
    y: Real | None = None  # [m]


class LandOnCar(msgspec.Struct, tag="land_on_car"):
    """Meet a moving car at its rendezvous point (x, y) at time `t_ns` (Unix ns).

    The drone flies to (x, y, approach_height), waits there, descends so as to reach
    `contact_height` at `t_ns` while tracking the car (`mocap/{car}`) once it is within
    `capture_radius`, and counts as met when it is at contact height within `tolerance` of the
    car. It stays with the car for `hold_s` (the hand-over), then climbs back to
    approach height and holds. The result reports error_m, wait_s and flight_s.
    """

    header: Header
    id: Ident
    car: Ident  # the car's mocap body, e.g. "car2"
    x: Real  # [m]
    y: Real  # [m]
    t_ns: TimeNs
    approach_height: Height = 0.5  # [m]
    contact_height: Height = 0.1  # [m] the drone's height when touching the car's roof
    tolerance: NonNeg = 0.1  # [m] horizontal, drone to car
    capture_radius: NonNeg = 0.5  # [m] track the car once it is this close
    window_s: NonNeg = 2.0  # [s] after t_ns still allowed to meet the car
    hold_s: NonNeg = 0.5  # [s] with the car after meeting it


class Return(msgspec.Struct, tag="return"):
    """Return to launch (the autopilot's RTL: climb, fly home, land, disarm)."""

    header: Header
    id: Ident


class Hold(msgspec.Struct, tag="hold"):
    """Stop and hold the current position (GUIDED)."""

    header: Header
    id: Ident


DroneCommand = TakeOff | GoTo | Follow | Land | LandOnCar | Return | Hold

Outcome = Literal["accepted", "refused", "completed", "failed", "canceled"]


class CommandResult(msgspec.Struct, omit_defaults=True):
    """One step in a command's fate. `refused` and `failed` say why in `reason`."""

    header: Header
    drone: Ident
    id: Ident  # the command's id
    command: str  # its kind: takeoff, goto, follow, land, land_on_car, return, hold
    outcome: Outcome
    reason: str = ""
    command_stamp_ns: TimeNs = 0  # the command's header stamp
    error_m: Real | None = None  # [m] final position error (land_on_car: drone to car)
    wait_s: Real | None = None  # [s] land_on_car: hovering at the point before descending
    flight_s: Real | None = None  # [s] from accepted to completed (land_on_car: to meeting)


LandedState = Literal["unknown", "on_ground", "in_air", "taking_off", "landing"]


class DroneStatus(msgspec.Struct):
    """An aerial agent's view of its drone at 10 Hz (position from the autopilot's estimate)."""

    header: Header
    drone: Ident
    link_ok: bool  # the autopilot's heartbeat is fresh
    heartbeat_age_ms: NonNeg  # since the last autopilot heartbeat (1e9 before the first)
    mode: str  # the autopilot's flight mode: GUIDED, LAND, RTL, STABILIZE, … ("" unknown)
    armed: bool
    landed: LandedState
    x: Real  # [m] world frame
    y: Real
    z: Real  # [m] height
    yaw: Real  # [rad] counter-clockwise from +x
    vx: Real = 0.0  # [m/s]
    vy: Real = 0.0
    vz: Real = 0.0  # [m/s] up
    battery_v: NonNeg = 0.0  # [V]
    battery_pct: Annotated[int, msgspec.Meta(ge=-1, le=100)] = -1  # -1: unknown
    command: str = ""  # id of the command being carried out ("" none)
    command_kind: str = ""
    phase: str = ""  # e.g. transit, wait, descend, meet, climb
    last_text: str = ""  # the autopilot's last STATUSTEXT
    mavlink_rx: int = 0
    mavlink_tx: int = 0
    mavlink_bad: int = 0  # datagrams that held no valid MAVLink
    bad_commands: int = 0  # command payloads that did not decode
    vision_sent: int = 0  # VISION_POSITION_ESTIMATE messages sent
