"""Several cars in one process: how the fleet benchmark fits 50 cars on two cores.

In the lab each car's agent runs on the car's own computer, and each virtual car's hardware
in its own process; `--car 1,2,3` hosts several in one, each with its own link, bus and
clock, so they still meet on the link exactly as separate processes would.
"""

from __future__ import annotations

from minicity.errors import InputError


def car_ids(text: str) -> list[str]:
    """`7` or `1,2,3`: the cars one process hosts."""
    ids = [c.strip() for c in text.split(",")]
    if not all(ids) or len(set(ids)) != len(ids):
        raise InputError("--car", "", f"{text!r}: an id, or distinct ids separated by commas")
    return ids
