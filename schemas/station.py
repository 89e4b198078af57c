"""Messages of the driver stations: what each station is doing, for the mainframe, the runner
and the experiment log (the commands themselves are `vehicle.ManualCommand`)."""

from __future__ import annotations

from typing import Literal

import msgspec

from schemas.header import Header, Ident, NonNeg, Real, TimeNs


class StationStatus(msgspec.Struct):
    """A driver station's state at 2 Hz, on `station/<station>/status`."""

    header: Header
    station: Ident
    car: Ident
    input: Literal["joystick", "keyboard", "script"]
    driver: str  # the driver's alias (never a name: sessions are pseudonymous)
    scenario: str
    session_start_ns: TimeNs
    intent: Literal["none", "manual", "auto"]  # what the station asks of the car
    car_mode: str  # the car's mode as last reported ("" before its first status)
    deadman: bool  # held
    speed: Real  # [m/s] commanded
    steer: Real  # [rad] commanded
    command_hz: NonNeg  # commands sent over the last second
    pose_age_ms: NonNeg | None = None  # own car's last mocap pose (None: none yet)
    warnings: list[str] = []
    leader: str = ""  # scripted driver: the car it follows ("end": the path's end)
    gap: Real | None = None  # [m] to that leader
