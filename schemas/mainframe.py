"""Messages of the mainframe and the experiment runner: plans, zone events, run control."""

from __future__ import annotations

from typing import Literal

import msgspec

from schemas.header import Header, Ident, NonNeg, Real, TimeNs


class PlanQueryMsg(msgspec.Struct):
    """A CAV asks its zone's coordinator for a plan, entering at t0 with speed v0 — or, with
    s0 > 0, from inside the zone: its front s0 past the entry at t0, the rest of its pass."""

    vehicle: Ident
    path: Ident
    t0_ns: TimeNs
    v0: NonNeg  # [m/s]
    length: NonNeg = 0.1  # [m]
    s0: NonNeg = 0.0  # [m] front bumper from the zone entry at t0
    seen_ns: TimeNs | None = None  # where the car is now: when …
    seen_s: Real | None = None  # [m] … its front bumper was here, from the zone entry
    vmax: NonNeg | None = None  # [m/s] the car's own top speed, if below the zone's


class PlanAnswerMsg(msgspec.Struct):
    """p(τ) = aτ³ + bτ² + cτ + d of the front bumper from the zone entry, τ = t − t0; or why
    there is none. `binding` names the constraint that fixed the exit time."""

    vehicle: str
    path: str
    feasible: bool
    t0_ns: TimeNs
    tf_ns: TimeNs
    a: float
    b: float
    c: float
    d: float
    binding: str
    reason: str = ""
    compute_us: float = 0.0


class ZoneEvent(msgspec.Struct):
    """What the results are made of: a plan (or none), a zone entry or exit, a CAV done."""

    header: Header
    kind: Literal["plan", "no_plan", "entry", "exit", "done", "failed", "rejoined"]
    vehicle: str
    zone: str
    path: str
    t_ns: TimeNs
    v: Real = 0.0  # [m/s] at the event (plans: the entry speed planned with)
    plan: PlanAnswerMsg | None = None


class MainframeStatus(msgspec.Struct):
    """The mainframe's progress, at 2 Hz: for the runner's progress bar and the log."""

    header: Header
    run: int
    t_s: Real  # [s] since the run's epoch
    modes: dict[str, int]  # mode → number of CAVs
    zones: dict[str, int]  # zone → CAVs in it
    plans: int
    done: int  # CAVs parked and the scenario's human cars through their passes …
    total: int  # … of the CAVs under control and those human cars
    stopped: bool = False
    reason: str = ""  # why the run was stopped (safety monitor)
    clock_offsets_ms: dict[str, float] = {}  # host → its clock's lead over the mainframe's


class RunControl(msgspec.Struct):
    """The runner starts or stops a run; the mainframe acts on it."""

    header: Header
    command: Literal["start", "stop", "fault"]  # fault: the runner injected `reason`
    run: int
    seed: int
    epoch_ns: TimeNs  # the run's t = 0
    reason: str = ""
