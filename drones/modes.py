"""ArduCopter's flight modes, as the emulator's autopilot and the aerial agent both name them
(the agent flies a real autopilot as well: it takes nothing from the emulator)."""

from __future__ import annotations

from enum import IntEnum


class Mode(IntEnum):
    """ArduCopter's custom_mode numbers for the modes emulated here."""

    STABILIZE = 0
    GUIDED = 4
    RTL = 6
    LAND = 9


# Every ArduCopter mode number → name (so the mode a ground station asks for can be named).
COPTER_MODES: dict[int, str] = {
    0: "STABILIZE", 1: "ACRO", 2: "ALT_HOLD", 3: "AUTO", 4: "GUIDED", 5: "LOITER", 6: "RTL",
    7: "CIRCLE", 9: "LAND", 11: "DRIFT", 13: "SPORT", 14: "FLIP", 15: "AUTOTUNE",
    16: "POSHOLD", 17: "BRAKE", 18: "THROW", 19: "AVOID_ADSB", 20: "GUIDED_NOGPS",
    21: "SMART_RTL", 22: "FLOWHOLD", 23: "FOLLOW", 24: "ZIGZAG", 25: "SYSTEMID",
    26: "AUTOROTATE", 27: "AUTO_RTL", 28: "TURTLE",
}
