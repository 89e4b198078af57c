"""The bridge's configuration file: which bodies, from which source, with what camera model.

Loaded through `minicity.config.load_file`, so a wrong type or unknown field is one line
naming the file and the field; `check()` adds the rules a type cannot say (unique ids, a
burst range that is a range, a source that has what it needs). Example:

    source: mixed               # emulated | motioncapture | mixed
    rate_hz: 100                # the emulated camera clock [Hz]
    system: {type: vicon, hostname: 192.168.1.10}
    emulation:
      noise: {position_mm: 0.5, yaw_deg: 0.1}
      latency_ms: 5
      dropouts: {rate: 0.01, burst_min: 3, burst_max: 10}
    bodies:
      - {id: car7, name: Car07, origin: physical, max_speed: 1.5}
      - {id: car8, origin: virtual}
"""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from minicity.errors import InputError
from schemas.header import Ident

Positive = Annotated[float, msgspec.Meta(gt=0.0, le=1e6)]
NonNegF = Annotated[float, msgspec.Meta(ge=0.0, le=1e6)]
Fraction = Annotated[float, msgspec.Meta(ge=0.0, lt=1.0)]
Frames = Annotated[int, msgspec.Meta(ge=1, le=100_000)]

SourceKind = Literal["emulated", "motioncapture", "mixed"]


class Body(msgspec.Struct, forbid_unknown_fields=True):
    """One rigid body: its vehicle id on the link and its name in the capture system."""

    id: Ident  # the `mocap/{body}` key chunk, e.g. the vehicle id "car7"
    name: str = ""  # name in the capture system (default: the id)
    origin: Literal["physical", "virtual", ""] = ""  # default: from the source kind
    max_speed: Positive = 2.0  # [m/s] fastest plausible motion (a 1:25 car: ~1.5 m/s)

    @property
    def system_name(self) -> str:
        return self.name or self.id


class Noise(msgspec.Struct, forbid_unknown_fields=True):
    position_mm: NonNegF = 0.5  # [mm] Gaussian σ on each of x, y, z
    yaw_deg: NonNegF = 0.1  # [deg] Gaussian σ on yaw


class Dropouts(msgspec.Struct, forbid_unknown_fields=True):
    """Occlusions: bursts of frames in which a body is not seen.

    `rate` is the long-run fraction of frames lost; each burst lasts a uniformly drawn
    `burst_min`…`burst_max` frames, and at least one frame is seen between two bursts.
    """

    rate: Fraction = 0.0
    burst_min: Frames = 3
    burst_max: Frames = 10


class Emulation(msgspec.Struct, forbid_unknown_fields=True):
    """The emulated camera system that turns ground truth into mocap frames."""

    noise: Noise = msgspec.field(default_factory=Noise)
    latency_ms: NonNegF = 5.0  # [ms] exposure → frame available
    latency_jitter_ms: NonNegF = 0.0  # [ms] Gaussian σ per frame (frames never overtake)
    dropouts: Dropouts = msgspec.field(default_factory=Dropouts)
    truth_timeout_ms: Positive = 100.0  # [ms] older truth is not extrapolated: body unseen
    seed: int = 0


class System(msgspec.Struct, forbid_unknown_fields=True):
    """A real capture system reached through the `motioncapture` library."""

    type: str = ""  # motioncapture backend: vicon, optitrack, qualisys, vrpn, mock, …
    hostname: str = ""  # the system's address (not needed by mock)
    options: dict[str, str | int | float | bool] = {}  # more backend options (port_command, …)
    rate_hz: Positive | None = None  # its frame rate, for health (default: rate_hz)
    latency_ms: NonNegF = 0.0  # [ms] its latency estimate: capture = receipt − this
    connect_timeout_s: Positive = 5.0  # restart the reader if not connected by then
    stall_timeout_s: Positive = 2.0  # restart the reader after this long without a frame
    restart_delay_s: NonNegF = 1.0


class Plausibility(msgspec.Struct, forbid_unknown_fields=True):
    margin_m: NonNegF = 0.02  # [m] allowed beyond max_speed × elapsed (noise, latency jitter)
    max_age_ms: Positive = 200.0  # [ms] a frame captured longer ago is stale
    future_ms: NonNegF = 50.0  # [ms] a frame captured further ahead means a wrong clock
    relock_frames: Frames = 10  # consecutive consistent frames that re-lock after a jump
    quaternion_tolerance: Annotated[float, msgspec.Meta(gt=0.0, lt=1.0)] = 0.1  # on |q|


class Health(msgspec.Struct, forbid_unknown_fields=True):
    publish_hz: Positive = 10.0  # health reports per second
    window_s: Positive = 1.0  # [s] rate measured over this window
    band: tuple[Positive, Positive] = (0.8, 1.2)  # acceptable rate, fraction of nominal
    lost_ms: Positive = 500.0  # [ms] no frame for this long: lost


class Viz(msgspec.Struct, forbid_unknown_fields=True):
    rate_hz: NonNegF = 25.0  # Foxglove poses/transforms per body per second (0: off)
    frame_id: str = "world"


class BridgeConfig(msgspec.Struct, forbid_unknown_fields=True):
    bodies: list[Body]
    source: SourceKind = "emulated"
    rate_hz: Positive = 100.0  # [Hz] the emulated camera clock
    emulation: Emulation = msgspec.field(default_factory=Emulation)
    system: System = msgspec.field(default_factory=System)
    plausibility: Plausibility = msgspec.field(default_factory=Plausibility)
    health: Health = msgspec.field(default_factory=Health)
    viz: Viz = msgspec.field(default_factory=Viz)
    scene_hz: NonNegF = 20.0  # [Hz] every body in one message, for the cars' emergency brakes

    def origin_of(self, body: Body) -> Literal["physical", "virtual"]:
        if body.origin:
            return body.origin
        return "physical" if self.source == "motioncapture" else "virtual"

    def physical(self) -> list[Body]:
        return [b for b in self.bodies if self.origin_of(b) == "physical"]

    def virtual(self) -> list[Body]:
        return [b for b in self.bodies if self.origin_of(b) == "virtual"]

    @property
    def system_rate_hz(self) -> float:
        return self.system.rate_hz or self.rate_hz


def check(cfg: BridgeConfig, source: str) -> BridgeConfig:
    """The rules beyond types; InputError(source, field, reason) at the first one broken."""
    if not cfg.bodies:
        raise InputError(source, "bodies", "at least one body is needed")
    ids: set[str] = set()
    names: set[str] = set()
    for i, body in enumerate(cfg.bodies):
        if body.id in ids:
            raise InputError(source, f"bodies[{i}].id", f"duplicate body id {body.id!r}")
        ids.add(body.id)
        if cfg.origin_of(body) == "physical":
            if body.system_name in names:
                raise InputError(
                    source, f"bodies[{i}].name", f"two bodies map {body.system_name!r}"
                )
            names.add(body.system_name)
        if cfg.source == "emulated" and body.origin == "physical":
            raise InputError(
                source, f"bodies[{i}].origin", "a physical body needs source motioncapture or mixed"
            )
        if cfg.source == "motioncapture" and body.origin == "virtual":
            raise InputError(
                source, f"bodies[{i}].origin", "a virtual body needs source emulated or mixed"
            )
        if cfg.source == "mixed" and not body.origin:
            raise InputError(
                source, f"bodies[{i}].origin", "with source mixed, say physical or virtual"
            )
    drop = cfg.emulation.dropouts
    if drop.burst_min > drop.burst_max:
        raise InputError(source, "emulation.dropouts.burst_min", "larger than burst_max")
    mean_burst = (drop.burst_min + drop.burst_max) / 2
    if drop.rate > mean_burst / (mean_burst + 1):
        raise InputError(
            source,
            "emulation.dropouts.rate",
            f"at most {mean_burst / (mean_burst + 1):.3f} with bursts of {mean_burst:g} frames "
            "(one frame is seen between bursts)",
        )
    if cfg.source != "emulated" and not cfg.system.type:
        raise InputError(source, "system.type", f"source {cfg.source} needs a motioncapture type")
    if cfg.source != "emulated" and cfg.system.type != "mock" and not cfg.system.hostname:
        raise InputError(source, "system.hostname", f"system {cfg.system.type} needs a hostname")
    lo, hi = cfg.health.band
    if not lo < 1.0 < hi:
        raise InputError(source, "health.band", "must hold 1.0 (the nominal rate) strictly inside")
    return cfg
