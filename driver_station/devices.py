"""Input devices behind one interface: an SDL joystick (wheel + pedals, gamepad) read through
a mapping, or the keyboard. Each turns SDL events and state into `Controls`.

Keyboard: ↑/W throttle, ↓/S brake, ←/A and →/D steer (the angle ramps while held and returns
when released), Space deadman (hold it), M take over, H hand back, E e-stop, R release the
e-stop, V reverse, +/− zoom, F12 screenshot, Q or closing the window quits. The action keys
also work with a joystick, whenever the window has the focus.
"""

from __future__ import annotations

import os
from types import ModuleType
from typing import Any

from driver_station.controls import Action, Controls
from driver_station.mapping import Mapping, Reader, needs
from minicity.errors import InputError

KEY_STEER_RATE = 2.5  # [1/s] full lock in 0.4 s while a steering key is held
KEY_RETURN_RATE = 4.0  # [1/s] back to straight when released


def load_pygame(headless: bool) -> ModuleType:
    """pygame with display, joystick and font initialised; SDL's dummy video driver when
    headless (no window, but everything renders and joysticks work)."""
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
    os.environ.setdefault("SDL_JOYSTICK_ALLOW_BACKGROUND_EVENTS", "1")  # a wheel works unfocused
    if headless:
        os.environ["SDL_VIDEODRIVER"] = "dummy"
    import pygame

    pygame.display.init()
    pygame.joystick.init()
    pygame.font.init()
    return pygame


def open_window(pygame: ModuleType, title: str, size: tuple[int, int] = (960, 640)) -> Any:
    """The station's window (off-screen with the dummy driver); InputError if there is no
    display to open it on."""
    try:
        screen = pygame.display.set_mode(size)
    except pygame.error as exc:
        raise InputError("window", "", f"cannot open one ({exc}); run with --headless") from None
    pygame.display.set_caption(title)
    return screen


def key_actions(pygame: ModuleType) -> dict[int, Action]:
    return {pygame.K_m: "manual", pygame.K_h: "auto", pygame.K_e: "estop",
            pygame.K_r: "estop_release", pygame.K_v: "reverse", pygame.K_q: "quit",
            pygame.K_F12: "screenshot", pygame.K_PLUS: "zoom_in", pygame.K_EQUALS: "zoom_in",
            pygame.K_KP_PLUS: "zoom_in", pygame.K_MINUS: "zoom_out", pygame.K_KP_MINUS: "zoom_out"}


class JoystickInput:
    """One SDL joystick read through a mapping; survives unplugging (reads None meanwhile)."""

    def __init__(self, pygame: ModuleType, mapping: Mapping, source: str) -> None:
        self.pg = pygame
        self.mapping = mapping
        self.source = source
        self.reader = Reader(mapping)
        self.joystick: Any = None
        self.name = ""
        self.lost = 0  # times it went away
        self._open(required=True)

    def _open(self, required: bool) -> bool:
        pg = self.pg
        names = [pg.joystick.Joystick(i).get_name() for i in range(pg.joystick.get_count())]
        for i, name in enumerate(names):
            if self.mapping.device.lower() in name.lower():
                js = pg.joystick.Joystick(i)
                axes, buttons = needs(self.mapping)
                if js.get_numaxes() < axes:
                    raise InputError(self.source, "axis", f"device {name!r} has "
                                     f"{js.get_numaxes()} axes, the mapping uses {axes}")
                if js.get_numbuttons() < buttons:
                    raise InputError(self.source, "buttons", f"device {name!r} has "
                                     f"{js.get_numbuttons()} buttons, the mapping uses {buttons}")
                self.joystick, self.name = js, name
                return True
        if required:
            want = f" named like {self.mapping.device!r}" if self.mapping.device else ""
            raise InputError("--input joystick", "", f"no joystick{want} found (SDL sees "
                             f"{len(names)}: {', '.join(names) or 'none'})")
        return False

    def handle(self, event: Any) -> None:
        pg = self.pg
        if event.type == pg.JOYDEVICEREMOVED and self.joystick is not None and (
                event.instance_id == self.joystick.get_instance_id()):
            self.joystick = None
            self.lost += 1
        elif event.type == pg.JOYDEVICEADDED and self.joystick is None:
            try:
                self._open(required=False)
            except InputError:
                pass

    def raw(self) -> tuple[list[float], list[bool]] | None:
        js = self.joystick
        if js is None:
            return None
        return ([js.get_axis(i) for i in range(js.get_numaxes())],
                [bool(js.get_button(i)) for i in range(js.get_numbuttons())])

    def read(self, dt: float) -> Controls | None:
        raw = self.raw()
        return None if raw is None else self.reader.read(*raw)


class KeyboardInput:
    """The keyboard as a wheel: keys held are pedals, the steering angle ramps."""

    def __init__(self, pygame: ModuleType) -> None:
        self.pg = pygame
        self.held: set[int] = set()
        self.steer = 0.0
        self.name = "keyboard"

    def handle(self, event: Any) -> None:
        if event.type == self.pg.KEYDOWN:
            self.held.add(event.key)
        elif event.type == self.pg.KEYUP:
            self.held.discard(event.key)

    def read(self, dt: float) -> Controls:
        pg, h = self.pg, self.held
        left = pg.K_LEFT in h or pg.K_a in h
        right = pg.K_RIGHT in h or pg.K_d in h
        target = (1.0 if left else 0.0) - (1.0 if right else 0.0)
        rate = KEY_STEER_RATE if target != 0.0 else KEY_RETURN_RATE
        step = rate * max(0.0, dt)
        self.steer = min(target, self.steer + step) if target > self.steer else max(
            target, self.steer - step)
        return Controls(steer=self.steer,
                        throttle=1.0 if (pg.K_UP in h or pg.K_w in h) else 0.0,
                        brake=1.0 if (pg.K_DOWN in h or pg.K_s in h) else 0.0,
                        deadman=pg.K_SPACE in h)
