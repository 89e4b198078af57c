"""The axis/button mapping file: which axis of a device steers, accelerates and brakes, and how
its raw values (−1 … 1, as SDL reports them) become `Controls`. Pure.

    device: "G29"                  # the first joystick whose name contains this ("" = the first)
    steer:    {axis: 0, left: -1.0, centre: 0.0, right: 1.0, dead_zone: 0.02}
    throttle: {axis: 2, rest: 1.0, full: -1.0, dead_zone: 0.05}
    brake:    {axis: 3, rest: 1.0, full: -1.0}          # optional: no brake pedal
    deadman:  {button: 4}          # held button; or a pedal: {pedal: {axis: 1, rest: 1, full: -1}}
    buttons:  {manual: 9, auto: 8, estop: 0, estop_release: 1, reverse: 5, screenshot: 3}
    pedal_mode: acceleration       # pedals accelerate/brake (a car); `speed`: throttle = speed
    limits:   {max_speed: 0.5, max_steer: 0.4}          # see shaper.ShaperParams

Each axis may say `invert: true` to flip its raw value first; `left`/`right` and `rest`/`full`
express direction and range, so a calibration only has to record raw values. Read with
`minicity.config.load_file`: every mistake is an `InputError` naming the file and field.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import msgspec
import yaml

from driver_station.controls import Action, Controls
from driver_station.shaper import ShaperParams
from minicity.config import load_file
from minicity.errors import InputError

Index = msgspec.Meta(ge=0, le=255)


class SteerAxis(msgspec.Struct, forbid_unknown_fields=True):
    axis: int
    left: float = -1.0  # raw value at full left lock
    centre: float = 0.0  # raw value with the wheel straight
    right: float = 1.0  # raw value at full right lock
    dead_zone: float = 0.02  # fraction of the half range around the centre read as straight
    invert: bool = False


class PedalAxis(msgspec.Struct, forbid_unknown_fields=True):
    axis: int
    rest: float = 0.0  # raw value released
    full: float = 1.0  # raw value floored
    dead_zone: float = 0.05  # fraction of travel read as released
    invert: bool = False


class DeadmanInput(msgspec.Struct, forbid_unknown_fields=True):
    """Held while driving: a button, or a pedal pressed past `threshold` of its travel."""

    button: int | None = None
    pedal: PedalAxis | None = None
    threshold: float = 0.5


class Buttons(msgspec.Struct, forbid_unknown_fields=True):
    manual: int | None = None  # take the car over (request manual mode)
    auto: int | None = None  # hand back to automation
    estop: int | None = None  # engage the e-stop for every car
    estop_release: int | None = None
    reverse: int | None = None  # toggle reverse (at standstill only)
    screenshot: int | None = None  # save the window as PNG


class Limits(msgspec.Struct, forbid_unknown_fields=True):
    """Overrides of the command shaper's limits (units as in `ShaperParams`)."""

    max_speed: float | None = None
    max_reverse: float | None = None
    max_steer: float | None = None
    accel: float | None = None
    brake: float | None = None
    coast: float | None = None
    steer_rate: float | None = None


class Mapping(msgspec.Struct, forbid_unknown_fields=True):
    steer: SteerAxis
    throttle: PedalAxis
    deadman: DeadmanInput  # required: a safety feature is never assumed
    brake: PedalAxis | None = None
    buttons: Buttons = msgspec.field(default_factory=Buttons)
    device: str = ""
    pedal_mode: Literal["acceleration", "speed"] = "acceleration"
    limits: Limits = msgspec.field(default_factory=Limits)


# A generic gamepad or joystick: left stick X steers, Y forward accelerates and back brakes;
# A (button 0) is the deadman, held; B takes over, X hands back, Y e-stops, LB releases it.
DEFAULT_MAPPING = Mapping(
    steer=SteerAxis(axis=0, dead_zone=0.05),
    throttle=PedalAxis(axis=1, rest=0.0, full=-1.0, dead_zone=0.05),
    brake=PedalAxis(axis=1, rest=0.0, full=1.0, dead_zone=0.05),
    deadman=DeadmanInput(button=0),
    buttons=Buttons(manual=1, auto=2, estop=3, estop_release=4, reverse=5),
)


def check(m: Mapping, source: str) -> Mapping:
    """Refuse what would drive wrongly: empty ranges, a centre outside its range, a deadman
    that cannot be held. Returns `m`."""

    def fail(field: str, reason: str) -> InputError:
        return InputError(source, field, reason)

    s = m.steer
    if not (min(s.left, s.right) < s.centre < max(s.left, s.right)):
        raise fail("steer.centre", f"{s.centre} must lie between left {s.left} and right "
                   f"{s.right}")
    axes: list[tuple[str, PedalAxis]] = [("throttle", m.throttle)]
    if m.brake is not None:
        axes.append(("brake", m.brake))
    if m.deadman.pedal is not None:
        axes.append(("deadman.pedal", m.deadman.pedal))
    for name, a in axes:
        if a.rest == a.full:
            raise fail(f"{name}.full", f"must differ from rest ({a.rest})")
        if not 0.0 <= a.dead_zone < 0.5:
            raise fail(f"{name}.dead_zone", f"must be within [0, 0.5), got {a.dead_zone}")
    if not 0.0 <= s.dead_zone < 0.5:
        raise fail("steer.dead_zone", f"must be within [0, 0.5), got {s.dead_zone}")
    indices = [("steer.axis", s.axis), *((f"{n}.axis", a.axis) for n, a in axes),
               ("deadman.button", m.deadman.button),
               *((f"buttons.{k}", getattr(m.buttons, k)) for k in m.buttons.__struct_fields__)]
    for name, idx in indices:
        if idx is not None and not 0 <= idx <= 255:
            raise fail(name, f"must be an index within 0–255, got {idx}")
    d = m.deadman
    if (d.button is None) == (d.pedal is None):
        raise fail("deadman", "give exactly one of button, pedal")
    if not 0.0 < d.threshold < 1.0:
        raise fail("deadman.threshold", f"must be within (0, 1), got {d.threshold}")
    for k in m.limits.__struct_fields__:
        v = getattr(m.limits, k)
        if v is not None and not v > 0.0:
            raise fail(f"limits.{k}", f"must be positive, got {v}")
    return m


def load_mapping(path: str | Path) -> Mapping:
    """Read and check a mapping file; InputError (file, field, reason) on any mistake."""
    return check(load_file(path, Mapping), str(path))


def save_mapping(m: Mapping, path: str | Path) -> None:
    """Write a mapping as YAML (what a calibration produces), unset fields left out."""
    data = msgspec.to_builtins(m)
    data = _drop_none(data)
    text = "# minicity driver-station mapping (written by `minicity drive --calibrate`)\n"
    Path(path).write_text(text + yaml.safe_dump(data, sort_keys=False), encoding="utf-8")


def _drop_none(value: object) -> object:
    if isinstance(value, dict):
        return {k: _drop_none(v) for k, v in value.items() if v is not None}
    return value


def shaper_params(m: Mapping, base: ShaperParams | None = None) -> ShaperParams:
    """The shaper's limits with the mapping's overrides applied."""
    p = base or ShaperParams()
    overrides = {k: getattr(m.limits, k) for k in m.limits.__struct_fields__
                 if getattr(m.limits, k) is not None}
    return ShaperParams(**{**p.as_dict(), **overrides, "pedal_mode": m.pedal_mode})


def needs(m: Mapping) -> tuple[int, int]:
    """(axes, buttons) a device must have for this mapping."""
    axes = [m.steer.axis, m.throttle.axis]
    if m.brake is not None:
        axes.append(m.brake.axis)
    if m.deadman.pedal is not None:
        axes.append(m.deadman.pedal.axis)
    buttons = [b for b in (m.deadman.button, *(getattr(m.buttons, k)
                                                for k in m.buttons.__struct_fields__))
               if b is not None]
    return max(axes) + 1, (max(buttons) + 1 if buttons else 0)


# --- raw → normalised ---------------------------------------------------------------------
def steer_value(a: SteerAxis, raw: float) -> float:
    """−1 (right) … +1 (left) from a raw axis value, with the dead zone around the centre."""
    r = -raw if a.invert else raw
    d = r - a.centre
    side = a.left - a.centre
    if d * side >= 0.0:  # towards the left lock
        n = d / side
    else:
        n = -d / (a.right - a.centre)
    n = max(-1.0, min(1.0, n))
    mag = abs(n)
    if mag <= a.dead_zone:
        return 0.0
    return (mag - a.dead_zone) / (1.0 - a.dead_zone) * (1.0 if n > 0 else -1.0)


def pedal_value(a: PedalAxis, raw: float) -> float:
    """0 (released) … 1 (floored), with the dead zone at the released end."""
    r = -raw if a.invert else raw
    p = max(0.0, min(1.0, (r - a.rest) / (a.full - a.rest)))
    if p <= a.dead_zone:
        return 0.0
    return (p - a.dead_zone) / (1.0 - a.dead_zone)


class Reader:
    """Turns raw device states into `Controls`; remembers buttons to report presses as edges."""

    def __init__(self, mapping: Mapping) -> None:
        self.mapping = mapping
        self._held: set[int] = set()
        self._actions: list[tuple[int, Action]] = [
            (idx, name) for name in mapping.buttons.__struct_fields__  # type: ignore[misc]
            if (idx := getattr(mapping.buttons, name)) is not None
        ]

    def read(self, axes: list[float], buttons: list[bool]) -> Controls:
        m = self.mapping

        def axis(i: int) -> float:
            return axes[i] if i < len(axes) else 0.0

        def button(i: int) -> bool:
            return buttons[i] if i < len(buttons) else False

        c = Controls(steer=steer_value(m.steer, axis(m.steer.axis)),
                     throttle=pedal_value(m.throttle, axis(m.throttle.axis)))
        if m.brake is not None:
            c.brake = pedal_value(m.brake, axis(m.brake.axis))
        d = m.deadman
        if d.button is not None:
            c.deadman = button(d.button)
        elif d.pedal is not None:
            c.deadman = pedal_value(d.pedal, axis(d.pedal.axis)) >= d.threshold
        held = {i for i in range(len(buttons)) if buttons[i]}
        for idx, name in self._actions:
            if idx in held and idx not in self._held:
                c.actions.append(name)
        self._held = held
        return c
