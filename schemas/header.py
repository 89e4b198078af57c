"""The header every minicity message carries, and the numeric types messages are built from.

Times are integer nanoseconds since the Unix epoch (wall clock, shared on one machine and
kept in step across machines by chrony/PTP in the lab). Floats are SI units.
"""

from __future__ import annotations

from typing import Annotated

import msgspec

# A finite real number: JSON cannot carry NaN (it is encoded as null and rejected), and the
# bounds reject the infinities that an overflowing literal such as 1e999 decodes to.
Real = Annotated[float, msgspec.Meta(ge=-1e12, le=1e12)]
# A non-negative finite real (lengths, speeds as magnitudes, rates).
NonNeg = Annotated[float, msgspec.Meta(ge=0.0, le=1e12)]
# Unix time in integer nanoseconds; at most int64 (year 2262): JSON integers have no limit, and
# consumers turn times into float seconds, which overflows (OverflowError) beyond about 1e308.
TimeNs = Annotated[int, msgspec.Meta(ge=0, le=2**63 - 1)]
# An identifier usable as one key-expression chunk (no '/', wildcards or spaces). `(?!\n)`: in
# Python's `re` (which msgspec uses) `$` alone also matches before a trailing newline.
Ident = Annotated[str, msgspec.Meta(pattern=r"^[A-Za-z0-9_.\-]{1,64}(?!\n)$")]


class Header(msgspec.Struct, frozen=True):
    """Who sent a message, its place in that sender's sequence, and when it was created."""

    source: str  # node name of the sender, e.g. "agent/7"
    seq: Annotated[int, msgspec.Meta(ge=0)]  # per-publisher counter, starts at 0
    stamp_ns: TimeNs  # creation time


class Stamped(msgspec.Struct):
    """Only the timing fields of any message: lets the recorder read them without the rest."""

    header: Header | None = None
    timestamp: dict[str, int] | None = None  # Foxglove messages carry {sec, nsec} instead
