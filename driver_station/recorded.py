"""A person's recorded driving, to drive again as a human car in a scenario.

A driving session (driver_station/sessionlog.py) holds the speed a person asked for at every
command, and whether they held the dead-man button. Replayed word for word, the steering
would leave the lane within a metre (it answered another run's car, another pose), and the
speed would run into cars that were not there. So what is replayed is the person's *wish*:
their requested speed over time from when they first drove (0 while the button was
released), as the desired speed of the scripted driver (driver_station/human.py), which keeps
its lane and its distance to the car ahead as before. A run longer than the session starts
the recording over. Pure after loading.
"""

from __future__ import annotations

from bisect import bisect_right
from dataclasses import dataclass
from pathlib import Path

from driver_station.sessionlog import read_session
from minicity.errors import InputError

NS = 1_000_000_000


@dataclass(frozen=True, slots=True)
class SpeedProfile:
    """Requested speed [m/s] over time [s] since the first command, step-wise."""

    times: tuple[float, ...]
    speeds: tuple[float, ...]

    @property
    def duration(self) -> float:
        return self.times[-1] if self.times[-1] > 0.0 else 1.0

    def at(self, t: float) -> float:
        """The speed asked for at t seconds in (the recording over again past its end)."""
        t = max(0.0, t) % self.duration
        return self.speeds[max(bisect_right(self.times, t) - 1, 0)]


def load_profile(path: str | Path, field: str = "--replay") -> SpeedProfile:
    """The speed profile of the session at `path`; InputError naming it if it has none."""
    try:
        data = read_session(path)
    except (OSError, ValueError) as exc:
        raise InputError(str(path), field, f"not a readable driving session: {exc}") from None
    cmds = [(t, max(0.0, speed) if deadman else 0.0) for t, speed, _, deadman, _ in data.commands]
    first = next((k for k, (_, v) in enumerate(cmds) if v > 0.0), len(cmds))
    cmds = cmds[first:]  # from when the person first drove (a wait for the start is not theirs)
    if len(cmds) < 2:
        raise InputError(str(path), field, "has no driving to replay (fewer than 2 commands "
                         "with the dead-man button held)")
    t0 = cmds[0][0]
    return SpeedProfile(tuple((t - t0) / NS for t, _ in cmds), tuple(v for _, v in cmds))
