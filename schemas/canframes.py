"""CAN frames of a car: the VESC motor controller's commands and status, the steering servo's.

Every frame is coded as `vesc.dbc` (or the lab's DBC) defines it, nowhere by hand. VESC frames
carry the controller id in the low byte of their 29-bit id (`EID = command << 8 | id`); the DBC
defines them for id 0, and this module adds or strips the id.

cantools reads the DBC and converts each signal's value to its raw integer and back; the bits
are placed by a layout derived once per message from cantools' own encoding of each signal
alone (`_layout`), because cantools' general packing costs ~20 µs a frame and a car's bus
carries 300 frames a second (sim runs every car's in one process). A message whose signals
are not plain integer fields is packed by cantools itself.
"""

from __future__ import annotations

import functools
import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import can
import cantools
from cantools.database.can import Database
from cantools.database.can import Message as DbcMessage

DBC_PATH = Path(__file__).with_name("vesc.dbc")
VESC_BROADCAST = 255  # a VESC accepts its own id or this one

# VESC command numbers (comm_can.c), for frames whose name starts with VESC_.
SET_DUTY, SET_CURRENT, SET_CURRENT_BRAKE, SET_RPM = 0, 1, 2, 3
STATUS, STATUS_4, PING, PONG, STATUS_5 = 9, 16, 17, 18, 27
SERVO_CMD_ID, SERVO_STATUS_ID = 0x300, 0x301
VESC_STATUS_COMMANDS = frozenset({STATUS, STATUS_4, STATUS_5})


class FrameError(ValueError):
    """A frame that is not one of ours, or whose data does not decode."""


@dataclass(frozen=True, slots=True)
class Frame:
    """A decoded frame: its DBC name, the VESC id it is for or from (None for the servo)."""

    name: str
    node: int | None
    signals: dict[str, float]


# The frames the stack sends and reads: a DBC given instead of ours must define them all.
REQUIRED = ("VESC_SET_DUTY", "VESC_SET_CURRENT", "VESC_SET_CURRENT_BRAKE", "VESC_SET_RPM",
            "VESC_STATUS", "VESC_STATUS_4", "VESC_PING", "VESC_PONG", "VESC_STATUS_5",
            "SERVO_CMD", "SERVO_STATUS")


class DbcError(ValueError):
    """A DBC file that cannot serve: unreadable, not a DBC, or missing one of our frames."""

    def __init__(self, path: str, reason: str) -> None:
        self.path, self.reason = path, reason
        super().__init__(f"{path}: {reason}")


def dbc_path() -> str:
    """Ours, or the lab's (`MINICITY_DBC`: e.g. another firmware's signal scaling)."""
    return os.environ.get("MINICITY_DBC") or str(DBC_PATH)


@functools.cache
def database() -> Database:
    path = dbc_path()
    try:
        db = cantools.database.load_file(path, database_format="dbc")
    except OSError as exc:
        raise DbcError(path, exc.strerror or str(exc)) from None
    except Exception as exc:  # cantools raises its own parse errors, of several kinds
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise DbcError(path, f"not a valid DBC file: {first}") from None
    if not isinstance(db, Database):
        raise DbcError(path, "not a CAN database")
    names = {m.name for m in db.messages}
    missing = [n for n in REQUIRED if n not in names]
    if missing:
        raise DbcError(path, f"BO_ {missing[0]}: frame missing (needs {', '.join(REQUIRED)})")
    return db


@functools.cache
def _tables() -> tuple[dict[int, DbcMessage], dict[int, DbcMessage]]:
    """(VESC messages by command number, servo messages by 11-bit id)."""
    vesc, std = {}, {}
    for m in database().messages:
        if m.is_extended_frame:
            vesc[m.frame_id >> 8] = m
        else:
            std[m.frame_id] = m
    return vesc, std


@functools.cache
def _message(name: str) -> DbcMessage:
    return database().get_message_by_name(name)


@dataclass(frozen=True, slots=True)
class _Field:
    """One signal as a bit field of the frame read as one integer: the big-endian reading for
    a big-endian (Motorola) signal, the little-endian one for a little-endian (Intel) one;
    with what coding it checks, looked up once."""

    name: str
    little: bool
    shift: int
    length: int
    signed: bool
    to_raw: Callable[[float], int | float]  # cantools' conversion of the signal, both ways
    to_scaled: Callable[[int, bool], Any]
    lo: int  # the raw range the field holds
    hi: int
    minimum: float  # the DBC's range (±inf where it gives none)
    maximum: float
    slack: float  # half an LSB: what a decoded value may lie beyond the range


def _alone(m: DbcMessage, name: str, raw: int) -> int:
    """The frame cantools encodes with signal `name` at `raw` and every other at 0, read as
    one integer in that signal's byte order."""
    sig = m.get_signal_by_name(name)
    data = m.encode({s.name: raw if s.name == name else 0 for s in m.signals}, scaling=False,
                    strict=False)
    return int.from_bytes(data, "little" if sig.byte_order == "little_endian" else "big")


@functools.cache
def _layout(name: str) -> tuple[_Field, ...] | None:
    """Message `name`'s signals as bit fields, or None if one is not a plain integer field
    (a float, a multiplexed signal: cantools packs those)."""
    m = _message(name)
    fields = []
    for sig in m.signals:
        if sig.is_float or sig.conversion.is_float or sig.is_multiplexer or sig.multiplexer_ids:
            return None
        ones = (1 << sig.length) - 1
        mask = _alone(m, sig.name, -1 if sig.is_signed else ones)
        shift = (mask & -mask).bit_length() - 1
        if shift < 0 or mask >> shift != ones or _alone(m, sig.name, 1) != 1 << shift:
            return None  # not contiguous, or not in the order read
        lo, hi = (-(1 << (sig.length - 1)), (1 << (sig.length - 1)) - 1) if sig.is_signed \
            else (0, ones)
        fields.append(_Field(
            sig.name, sig.byte_order == "little_endian", shift, sig.length, sig.is_signed,
            sig.conversion.numeric_scaled_to_raw, sig.conversion.raw_to_scaled, lo, hi,
            -math.inf if sig.minimum is None else sig.minimum,
            math.inf if sig.maximum is None else sig.maximum, abs(sig.scale) / 2))
    return tuple(fields)


def _pack(m: DbcMessage, fields: tuple[_Field, ...], signals: dict[str, Any],
          strict: bool = True) -> bytes:
    """The frame's data; a raw value its field cannot hold is an error, and (`strict`) a
    value outside its DBC range."""
    big = little = 0
    for f in fields:
        value = signals[f.name]
        if strict and not f.minimum <= value <= f.maximum:
            raise ValueError(f"{m.name}.{f.name} = {value} is outside "
                             f"[{f.minimum}, {f.maximum}]")
        raw = int(f.to_raw(value))
        if not f.lo <= raw <= f.hi:
            raise ValueError(f"{m.name}.{f.name}: raw value {raw} does not fit {f.length} bits")
        raw &= (1 << f.length) - 1
        if f.little:
            little |= raw << f.shift
        else:
            big |= raw << f.shift
    n = m.length
    return (big | int.from_bytes(little.to_bytes(n, "little"), "big")).to_bytes(n, "big")


def _unpack(fields: tuple[_Field, ...], data: bytes) -> dict[str, float]:
    big, little = int.from_bytes(data, "big"), int.from_bytes(data, "little")
    out = {}
    for f in fields:
        raw = ((little if f.little else big) >> f.shift) & ((1 << f.length) - 1)
        if f.signed and raw >> (f.length - 1):
            raw -= 1 << f.length
        out[f.name] = float(f.to_scaled(raw, False))
    return out


def _encode(m: DbcMessage, signals: dict[str, Any]) -> bytes:
    """Encode through the DBC; out-of-range values are an error, checked here once (cantools'
    own strict check costs three times the encoding)."""
    fields = _layout(m.name)
    if fields is not None:
        return _pack(m, fields, signals)
    for sig in m.signals:
        value = signals[sig.name]
        if (sig.minimum is not None and value < sig.minimum) or (
                sig.maximum is not None and value > sig.maximum):
            raise ValueError(f"{m.name}.{sig.name} = {value} is outside "
                             f"[{sig.minimum}, {sig.maximum}]")
    return bytes(m.encode(signals, scaling=True, strict=False))


def _check_node(node: int) -> int:
    if not 0 <= node <= 255:
        raise ValueError(f"VESC id {node} is not in 0..255")
    return node


def vesc_frame(name: str, node: int, **signals: float) -> can.Message:
    """A VESC frame (e.g. `vesc_frame("VESC_SET_CURRENT", 23, Current=51.0)`) for controller
    `node`."""
    m = _message(name)
    return can.Message(
        arbitration_id=m.frame_id | _check_node(node),
        is_extended_id=True,
        data=_encode(m, signals),
    )


@functools.cache
def _checksum_field(name: str) -> tuple[_Field, ...]:
    """Servo frame `name`'s Checksum field alone (its layout has one)."""
    return tuple(f for f in _layout(name) or () if f.name == "Checksum")


def _servo_checksum(data: bytes) -> int:
    return sum(data[:3]) & 0xFF


def servo_frame(name: str, **signals: float) -> can.Message:
    """A servo frame (SERVO_CMD or SERVO_STATUS); its checksum is filled in here."""
    m = _message(name)
    values: dict[str, Any] = {**signals, "Checksum": 0}
    data = _encode(m, values)
    values["Checksum"] = _servo_checksum(data)
    fields = _layout(m.name)
    if fields is None:
        data = _encode(m, values)
    else:  # the checksum's bits alone, into the frame encoded with a checksum of 0
        only = _pack(m, _checksum_field(m.name), values)
        data = bytes(a | b for a, b in zip(data, only, strict=True))
    return can.Message(arbitration_id=m.frame_id, is_extended_id=False, data=data)


def decode(msg: can.Message) -> Frame:
    """Decode one of our frames; FrameError for anything else (unknown id, bad length or
    checksum, a signal outside its DBC range), so a garbage frame is a counted rejection,
    never an exception elsewhere."""
    vesc, std = _tables()
    if msg.is_error_frame or msg.is_remote_frame:
        raise FrameError("error or remote frame")
    if msg.is_extended_id:
        m = vesc.get(msg.arbitration_id >> 8)
        node: int | None = msg.arbitration_id & 0xFF
        if m is None or msg.arbitration_id >> 16:
            raise FrameError(f"unknown extended id {msg.arbitration_id:#x}")
    else:
        m = std.get(msg.arbitration_id)
        node = None
        if m is None:
            raise FrameError(f"unknown id {msg.arbitration_id:#x}")
    data = bytes(msg.data)
    if len(data) != m.length:
        raise FrameError(f"{m.name}: {len(data)} data bytes, expected {m.length}")
    fields = _layout(m.name)
    if fields is not None:
        signals = _unpack(fields, data)
        if node is None and signals.get("Checksum") != _servo_checksum(data):
            raise FrameError(f"{m.name}: bad checksum")
        for f in fields:  # the raw field may hold more than the DBC allows (half an LSB slack)
            value = signals[f.name]
            if not f.minimum - f.slack <= value <= f.maximum + f.slack:
                raise FrameError(f"{m.name}.{f.name} = {value} is outside "
                                 f"[{f.minimum}, {f.maximum}]")
        return Frame(m.name, node, signals)
    try:
        decoded = m.decode(data, decode_choices=False, scaling=True)
    except Exception as exc:  # cantools raises several kinds
        raise FrameError(f"{m.name}: {exc}") from None
    if node is None and decoded.get("Checksum") != _servo_checksum(data):
        raise FrameError(f"{m.name}: bad checksum")
    for sig in m.signals:  # the raw field may hold more than the DBC allows (half an LSB slack)
        value, slack = decoded[sig.name], abs(sig.scale) / 2
        if (sig.minimum is not None and value < sig.minimum - slack) or (
                sig.maximum is not None and value > sig.maximum + slack):
            raise FrameError(f"{m.name}.{sig.name} = {value} is outside "
                             f"[{sig.minimum}, {sig.maximum}]")
    return Frame(m.name, node, {k: float(v) for k, v in decoded.items()})
