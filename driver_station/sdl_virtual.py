"""SDL's own virtual joystick, through ctypes on the SDL library pygame-ce uses, and a timeline
player that moves it: a device without hardware, for tests and demos.

`pygame.joystick.Joystick(i)` then reads it exactly as it reads a USB wheel — same SDL event
pump, same axis and button calls — so everything from the device on is the real code path.
SDL is per process: the joystick exists in the process that attaches it (the station runs the
player itself when given `--virtual-joystick FILE`).

    name: virtual wheel        # what SDL reports as the device name
    type: wheel                # SDL joystick type: gamepad, wheel, flightstick, throttle, …
    axes: 3
    buttons: 6
    steps:                     # held until the next step; times [s] from the start
      - {at: 0.0, axes: [0.0, -1.0, -1.0], buttons: [0]}
      - {at: 1.5, axes: [0.2, 0.4, -1.0], buttons: [0]}
"""

from __future__ import annotations

import ctypes
import ctypes.util
import glob
import os
from typing import Literal

import msgspec

from minicity.config import load_file
from minicity.errors import InputError

_TYPES = {"unknown": 0, "gamepad": 1, "wheel": 2, "arcade_stick": 3, "flightstick": 4,
          "dance_pad": 5, "guitar": 6, "drum_kit": 7, "arcade_pad": 8, "throttle": 9}
_DESC_VERSION = 1  # SDL_VIRTUAL_JOYSTICK_DESC_VERSION in SDL 2.24 – 2.32


class _Desc(ctypes.Structure):
    """SDL_VirtualJoystickDesc (SDL 2.24+)."""

    _fields_ = [
        ("version", ctypes.c_uint16), ("type", ctypes.c_uint16), ("naxes", ctypes.c_uint16),
        ("nbuttons", ctypes.c_uint16), ("nhats", ctypes.c_uint16),
        ("vendor_id", ctypes.c_uint16), ("product_id", ctypes.c_uint16),
        ("padding", ctypes.c_uint16), ("button_mask", ctypes.c_uint32),
        ("axis_mask", ctypes.c_uint32), ("name", ctypes.c_char_p),
        ("userdata", ctypes.c_void_p), ("Update", ctypes.c_void_p),
        ("SetPlayerIndex", ctypes.c_void_p), ("Rumble", ctypes.c_void_p),
        ("RumbleTriggers", ctypes.c_void_p), ("SetLED", ctypes.c_void_p),
        ("SendEffect", ctypes.c_void_p),
    ]


def sdl_library() -> ctypes.CDLL:
    """The SDL2 library this process has loaded for pygame (load pygame first)."""
    candidates: list[str] = []
    try:
        with open("/proc/self/maps", encoding="ascii", errors="replace") as f:
            for line in f:
                name = line.rsplit(" ", 1)[-1].strip()
                if "/libSDL2-2" in name or name.endswith("/libSDL2.so") or "/libSDL2-2.0" in name:
                    candidates.append(name)
    except OSError:
        pass
    import pygame  # loaded already: only to find its bundled library

    here = os.path.dirname(pygame.__file__)
    candidates += sorted(glob.glob(os.path.join(here, "..", "pygame_ce.libs", "libSDL2-2*")))
    found = ctypes.util.find_library("SDL2")
    if found:
        candidates.append(found)
    for path in candidates:
        try:
            lib = ctypes.CDLL(path)
            lib.SDL_JoystickAttachVirtualEx  # noqa: B018 — must exist (SDL ≥ 2.24)
            return lib
        except (OSError, AttributeError):
            continue
    raise OSError("no SDL2 library with virtual joysticks (SDL ≥ 2.24) is loaded")


class VirtualJoystick:
    """An attached virtual joystick; a context manager (detaching twice is safe)."""

    def __init__(self, naxes: int, nbuttons: int, name: str = "minicity virtual joystick",
                 kind: str = "gamepad", nhats: int = 0) -> None:
        lib = sdl_library()
        lib.SDL_JoystickAttachVirtualEx.argtypes = [ctypes.POINTER(_Desc)]
        lib.SDL_JoystickAttachVirtualEx.restype = ctypes.c_int
        lib.SDL_JoystickOpen.argtypes = [ctypes.c_int]
        lib.SDL_JoystickOpen.restype = ctypes.c_void_p
        lib.SDL_JoystickClose.argtypes = [ctypes.c_void_p]
        lib.SDL_JoystickDetachVirtual.argtypes = [ctypes.c_int]
        lib.SDL_JoystickSetVirtualAxis.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_int16]
        lib.SDL_JoystickSetVirtualButton.argtypes = [ctypes.c_void_p, ctypes.c_int,
                                                     ctypes.c_uint8]
        lib.SDL_GetError.restype = ctypes.c_char_p
        self._lib = lib
        self._name = name.encode()  # kept alive: SDL copies it, but only on attach
        desc = _Desc(version=_DESC_VERSION, type=_TYPES[kind], naxes=naxes, nbuttons=nbuttons,
                     nhats=nhats, name=self._name)
        self.index = lib.SDL_JoystickAttachVirtualEx(ctypes.byref(desc))
        if self.index < 0:
            raise OSError(f"SDL_JoystickAttachVirtualEx: {lib.SDL_GetError().decode()}")
        self._handle = lib.SDL_JoystickOpen(self.index)
        if not self._handle:
            raise OSError(f"SDL_JoystickOpen: {lib.SDL_GetError().decode()}")
        self.naxes, self.nbuttons = naxes, nbuttons

    def set_axis(self, axis: int, value: float) -> None:
        """value −1 … 1, as pygame reports it back."""
        v = max(-1.0, min(1.0, value))
        raw = round(v * 32767) if v >= 0 else round(v * 32768)
        self._lib.SDL_JoystickSetVirtualAxis(self._handle, axis, raw)

    def set_button(self, button: int, pressed: bool) -> None:
        self._lib.SDL_JoystickSetVirtualButton(self._handle, button, int(pressed))

    def close(self) -> None:
        if self._handle:
            self._lib.SDL_JoystickClose(self._handle)
            self._lib.SDL_JoystickDetachVirtual(self.index)
            self._handle = None

    def __enter__(self) -> VirtualJoystick:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# --- timelines ------------------------------------------------------------------------
class TimelineStep(msgspec.Struct, forbid_unknown_fields=True):
    at: float  # [s] from the start
    axes: list[float] = []  # −1 … 1; axes left out keep their value
    buttons: list[int] = []  # held during this step (the others released)


class Timeline(msgspec.Struct, forbid_unknown_fields=True):
    steps: list[TimelineStep]
    axes: int = 4
    buttons: int = 8
    name: str = "minicity virtual joystick"
    type: Literal["unknown", "gamepad", "wheel", "arcade_stick", "flightstick", "dance_pad",
                  "guitar", "drum_kit", "arcade_pad", "throttle"] = "gamepad"


def load_timeline(path: str) -> Timeline:
    t = load_file(path, Timeline)
    last = -1.0
    for i, step in enumerate(t.steps):
        if step.at < last:
            raise InputError(path, f"steps[{i}].at", "times must not decrease")
        last = step.at
        if len(step.axes) > t.axes:
            raise InputError(path, f"steps[{i}].axes", f"more than the {t.axes} axes")
        for b in step.buttons:
            if not 0 <= b < t.buttons:
                raise InputError(path, f"steps[{i}].buttons", f"no button {b} (0–{t.buttons - 1})")
        if any(not -1.0 <= a <= 1.0 for a in step.axes):
            raise InputError(path, f"steps[{i}].axes", "values must lie within −1 … 1")
    return t


class TimelinePlayer:
    """Moves a virtual joystick along a timeline: call `play(t)` before reading the device."""

    def __init__(self, timeline: Timeline) -> None:
        self.timeline = timeline
        self.joystick = VirtualJoystick(timeline.axes, timeline.buttons, timeline.name,
                                        timeline.type)
        self._applied = -1

    def play(self, t: float) -> None:
        """Apply the last step whose time has come (each step once)."""
        steps = self.timeline.steps
        k = self._applied
        while k + 1 < len(steps) and steps[k + 1].at <= t:
            k += 1
        if k == self._applied:
            return
        self._applied = k
        step = steps[k]
        for i, v in enumerate(step.axes):
            self.joystick.set_axis(i, v)
        held = set(step.buttons)
        for b in range(self.timeline.buttons):
            self.joystick.set_button(b, b in held)

    @property
    def finished(self) -> bool:
        return self._applied == len(self.timeline.steps) - 1

    def close(self) -> None:
        self.joystick.close()
