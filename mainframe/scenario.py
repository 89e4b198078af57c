"""Scenario files: which map, which vehicles where and when, which controller, which limits.

A scenario (`mainframe/scenarios/NAME.yaml`) is decoded with `minicity.config.load_file`, so a
mistake is one line naming the file, the field and the reason (exit code 2). Times are seconds
from the experiment's start, speeds m/s, distances m.

Release: every vehicle enters its first control zone at `release_s` with speed `entry_speed`.
To get there it waits at rest `stage_m` (+ the spacing to the vehicle released before it on the
same path) before its path's first zone entry, and starts with the constant acceleration that
reaches `entry_speed` over `stage_m`, then cruises: every car of a path starts together.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import msgspec

from mainframe.conflicts import unzoned
from mainframe.feasibility import Limits
from mainframe.idm import IdmParams
from mainframe.roadmap import RoadMap
from mainframe.safety import Safety
from minicity.config import field_of, load_file
from minicity.errors import InputError
from minicity.faults import check_rule
from schemas.admin import FaultRule
from schemas.vehicle import CarModel

SCENARIO_DIR = Path(__file__).resolve().parent / "scenarios"  # shipped with the package

Controller = Literal["optimal", "baseline"]


class LimitsSpec(msgspec.Struct, forbid_unknown_fields=True, frozen=True):
    vmin: float = 0.15
    vmax: float = 0.5
    umin: float = -0.45
    umax: float = 0.45


class SafetySpec(msgspec.Struct, forbid_unknown_fields=True, frozen=True):
    gamma: float = 0.07  # [m]
    rho: float = 1.0  # [s]


class IdmSpec(msgspec.Struct, forbid_unknown_fields=True, frozen=True):
    v0: float = 0.5  # [m/s] desired speed outside control zones
    T: float = 1.0  # noqa: N815 — [s] Treiber's symbol
    s0: float = 0.07  # [m]
    a: float = 0.45  # [m/s²]
    b: float = 0.45  # [m/s²]


class MocapSpec(msgspec.Struct, forbid_unknown_fields=True, frozen=True):
    rate_hz: float = 100.0
    noise_mm: float = 0.5  # emulated bodies
    noise_deg: float = 0.1
    latency_ms: float = 2.0
    viz_hz: float = 10.0  # Foxglove poses per body per second in the log (0: none)
    system: str = ""  # physical bodies: the motioncapture backend (vicon, optitrack, …)
    hostname: str = ""  # its address
    options: dict[str, str | int | float | bool] = {}  # more backend options
    names: dict[str, str] = {}  # vehicle id → rigid-body name in the system (default car<id>)


class DriverSpec(msgspec.Struct, forbid_unknown_fields=True, frozen=True):
    """A human car's scripted driver (driver_station/human.py): what is not given is drawn
    from the run's seed (reaction time, steering delay) or is the model's default."""

    v0: float | None = None  # [m/s] desired speed
    reaction_s: float | None = None  # [s] T'
    steer_delay_s: float | None = None  # [s]
    speed_noise: float | None = None  # σ_v: relative error of its own speed estimate
    gap_noise: float | None = None  # V_s: relative error of its gap estimate
    gap_accept_s: float | None = None  # [s] critical gap at a yield or stop sign
    replay: str | None = None  # a recorded session (MCAP): the person's speed, driven again


class FollowSpec(msgspec.Struct, forbid_unknown_fields=True, frozen=True):
    """A platoon member: outside zones its agent follows `leader` with a cooperative law on
    the leader's V2V state (vehicle_agent/cacc.py)."""

    leader: str
    headway_s: float = 0.6  # [s] time gap at speed
    standstill_m: float = 0.1  # [m] body gap at rest


class DisturbanceSpec(msgspec.Struct, forbid_unknown_fields=True, frozen=True):
    """A speed dip outside zones: from `at_s` (after the run's epoch) for `for_s` the car
    wants no more than `speed` — the test of a platoon's string stability."""

    at_s: float
    for_s: float
    speed: float
    decel: float = 0.3  # [m/s²] how hard it slows to `speed`


class VehicleSpec(msgspec.Struct, forbid_unknown_fields=True):
    id: str
    path: str
    release_s: float = 0.0
    entry_speed: float = 0.4  # [m/s]
    physical: bool = False  # a real car: its own CAN bus and the real mocap source
    human: bool = False  # driven by a (scripted) human through a driver station
    driver: DriverSpec | None = None  # that human's model (default: drawn per seed)
    can_interface: str | None = None  # physical cars: e.g. socketcan
    can_channel: str | None = None  # e.g. can0
    passes: int = 1  # control-zone passes to record before it parks
    start_s: float | None = None  # [m] where on its path it waits (a loop's car: anywhere
    # outside zones); default: before its first zone, queued by release time
    lap_on: bool = False  # a loop's car, its passes done, laps on, coordinated: parked on a
    # loop other routes share, it would block them
    car_model: CarModel | None = None  # an emulated car's model (default: the scenario's)
    vmax: float | None = None  # [m/s] its own top speed, below the zones' (a slow car)
    follow: FollowSpec | None = None  # a platoon member outside zones
    disturbance: DisturbanceSpec | None = None  # a speed dip outside zones


class DroneSpec(msgspec.Struct, forbid_unknown_fields=True):
    """A drone at its depot that delivers a parcel to a car (the `delivery` mission)."""

    id: str
    x: float = 0.0  # [m] depot
    y: float = 0.0
    deliver_to: str = ""  # vehicle id; empty: the drone only waits at its depot
    height: float = 1.0  # [m] cruise height


class ProcessFault(msgspec.Struct, forbid_unknown_fields=True, frozen=True):
    """A process fault the runner injects at `at_s` after the run's epoch (hil only).

    `kill`: SIGKILL. `stop`: SIGSTOP for `for_s`, then SIGCONT (a hung process whose
    connections stay open). `restart`: SIGKILL, and the same command again `for_s` later.
    `process` names a part of the run: agent<id>, emulator<id>, station<id>, mocap, mainframe,
    recorder (hil: restarted, it continues the log in the run's next part).
    """

    at_s: float
    process: str
    action: Literal["kill", "stop", "restart"]
    for_s: float = 0.0


class ScenarioFile(msgspec.Struct, forbid_unknown_fields=True):
    map: str
    vehicles: list[VehicleSpec]
    name: str = ""
    description: str = ""
    controller: Controller = "optimal"
    car_model: CarModel = "ideal"  # how imperfect the emulated cars are (docs/car_model.md)
    duration_s: float = 60.0  # [s] hard limit of one run
    runs: int = 1
    stage_m: float = 1.0  # [m] acceleration run-up before the first zone entry
    limits: LimitsSpec = LimitsSpec()
    safety: SafetySpec = SafetySpec()
    idm: IdmSpec = IdmSpec()
    mocap: MocapSpec = MocapSpec()
    # link fault rules (FaultRule: `key`, delay, loss, …) and process faults (ProcessFault:
    # `process`, `action`, `at_s`), in one list; `Scenario.link_faults`/`process_faults`
    faults: list[dict[str, object]] = []
    drones: list[DroneSpec] = []
    # the recorder gone mid-run (a full disk, killed, not restarted): stop the run safely
    # (every car e-stopped, the run failed), or run on unrecorded
    on_recorder_loss: Literal["stop", "run_on"] = "stop"
    variants: dict[str, dict[str, object]] = {}  # name → overrides, e.g. {baseline: {...}}


class Scenario(msgspec.Struct, frozen=True):
    """A checked scenario with its map loaded."""

    name: str
    source: str
    spec: ScenarioFile
    road: RoadMap
    link_faults: list[FaultRule] = []
    process_faults: list[ProcessFault] = []

    def car_model(self, vehicle: VehicleSpec) -> CarModel:
        return vehicle.car_model or self.spec.car_model

    @property
    def limits(self) -> Limits:
        s = self.spec.limits
        return Limits(s.vmin, s.vmax, s.umin, s.umax)

    @property
    def safety(self) -> Safety:
        return Safety(self.spec.safety.gamma, self.spec.safety.rho)

    @property
    def idm(self) -> IdmParams:
        i = self.spec.idm
        return IdmParams(v0=i.v0, time_headway=i.T, s0=i.s0, a=i.a, b=i.b)


def scenario_file(ref: str) -> Path:
    """A scenario given by name (`roundabout`) or path."""
    path = Path(ref)
    if path.suffix in (".yaml", ".yml") or "/" in ref:
        return path
    return SCENARIO_DIR / f"{ref}.yaml"


def load_scenario(ref: str, variant: str | None = None) -> Scenario:
    """Load and check a scenario; `variant` applies one of its named overrides."""
    from mainframe.mapfile import load_map

    path = scenario_file(ref)
    if not path.is_file():
        raise InputError(ref, "", "no such scenario file")
    spec = load_file(path, ScenarioFile)
    source = str(path)
    if variant:
        if variant not in spec.variants:
            raise InputError(source, "variants", f"no variant {variant!r} "
                             f"(has: {', '.join(spec.variants) or 'none'})")
        data = msgspec.to_builtins(spec)
        data.update(spec.variants[variant])
        spec = msgspec.convert(data, ScenarioFile)
    road = load_map(spec.map)
    spec = _replays_from(spec, path.parent)
    _check(spec, road, source)
    link_faults, process_faults = _faults(spec, source)
    return Scenario(spec.name or path.stem, source, spec, road, link_faults, process_faults)


def _faults(spec: ScenarioFile, source: str) -> tuple[list[FaultRule], list[ProcessFault]]:
    """Split `faults:` into link rules and process faults, each checked with its index."""
    rules, procs = [], []
    ids = {v.id for v in spec.vehicles}
    for i, item in enumerate(spec.faults):
        where = f"faults[{i}]"
        kind = ProcessFault if "process" in item else FaultRule
        try:
            fault = msgspec.convert(item, kind, strict=False)
        except msgspec.ValidationError as exc:
            field, reason = field_of(exc)
            raise InputError(source, f"{where}.{field}" if field != "(top level)" else where,
                             reason) from None
        if isinstance(fault, FaultRule):
            try:
                check_rule(fault)
            except ValueError as exc:
                raise InputError(source, where, str(exc)) from None
            rules.append(fault)
            continue
        name = fault.process
        car = name.removeprefix("agent").removeprefix("emulator").removeprefix("station")
        if name not in ("mainframe", "mocap", "recorder") and (car == name or car not in ids):
            raise InputError(source, f"{where}.process", f"{name!r} is no process of this "
                             "run (agent<id>, emulator<id>, station<id>, mocap, mainframe, "
                             "recorder)")
        if fault.action == "restart" and name == "mainframe":
            raise InputError(source, f"{where}.action", "the mainframe cannot be restarted "
                             "within a run (its world starts with the run)")
        if fault.at_s < -30.0 or fault.for_s < 0.0:
            raise InputError(source, where, "at_s must be ≥ −30 and for_s ≥ 0")
        procs.append(fault)
    return rules, procs


def _replays_from(spec: ScenarioFile, base: Path) -> ScenarioFile:
    """A driver's `replay` session, relative to the scenario file's folder, made absolute:
    every process of the run reads it, from wherever it runs."""
    vehicles = []
    for v in spec.vehicles:
        if v.driver is not None and v.driver.replay and not Path(v.driver.replay).is_absolute():
            where = str((base / v.driver.replay).resolve())
            v = msgspec.structs.replace(v, driver=msgspec.structs.replace(v.driver, replay=where))
        vehicles.append(v)
    return msgspec.structs.replace(spec, vehicles=vehicles)


# a driver model's field → (low, high, low allowed): what the station accepts
DRIVER_RANGES = {"v0": (0.0, 1.0, False), "reaction_s": (0.0, 3.0, False),
                 "steer_delay_s": (0.0, 1.0, True), "speed_noise": (0.0, 1.0, True),
                 "gap_noise": (0.0, 2.0, True), "gap_accept_s": (0.0, 10.0, True)}


def _check_driver(d: DriverSpec, human: bool, source: str, where: str) -> None:
    """A driver model's values within what the station accepts, and for a human car."""
    if not human:
        raise InputError(source, where, "a driver model is for a human car (human: true)")
    for name, (lo, hi, closed) in DRIVER_RANGES.items():
        x = getattr(d, name)
        if x is not None and not ((lo <= x if closed else lo < x) and x <= hi):
            raise InputError(source, f"{where}.{name}", f"{x} is outside "
                             f"{'[' if closed else '('}{lo:g}, {hi:g}]")
    if d.replay is not None and not Path(d.replay).is_file():
        raise InputError(source, f"{where}.replay", f"no such session file {d.replay!r}")


def _check(spec: ScenarioFile, road: RoadMap, source: str) -> None:
    from mainframe.mapfile import check_speed_limits

    seen: set[str] = set()
    for i, v in enumerate(spec.vehicles):
        where = f"vehicles[{i}]"
        if v.id in seen:
            raise InputError(source, f"{where}.id", f"duplicate vehicle id {v.id!r}")
        seen.add(v.id)
        if v.path not in road.paths:
            raise InputError(source, f"{where}.path",
                             f"no path {v.path!r} in map {road.name}")
        if not any(v.path in z.paths for z in road.zones.values()):
            raise InputError(source, f"{where}.path", f"path {v.path!r} is in no control zone")
        if v.vmax is not None and not spec.limits.vmin <= v.vmax <= spec.limits.vmax:
            raise InputError(source, f"{where}.vmax", f"{v.vmax} is outside the zones' "
                             f"[vmin, vmax] = [{spec.limits.vmin:g}, {spec.limits.vmax:g}]")
        top = spec.limits.vmax if v.vmax is None else v.vmax
        if not spec.limits.vmin <= v.entry_speed <= top:
            raise InputError(source, f"{where}.entry_speed",
                             f"{v.entry_speed} is outside [vmin, vmax]")
        if v.physical and not (v.can_interface and v.can_channel):
            raise InputError(source, f"{where}", "a physical vehicle needs can_interface and "
                             "can_channel")
        if v.physical and v.car_model:
            raise InputError(source, f"{where}.car_model", "a physical car is as it is: "
                             "car_model is for emulated cars")
        if v.driver is not None:
            _check_driver(v.driver, v.human, source, f"{where}.driver")
        if v.follow is not None:
            f = v.follow
            if f.leader == v.id or f.leader not in {u.id for u in spec.vehicles}:
                raise InputError(source, f"{where}.follow.leader", f"no other vehicle "
                                 f"{f.leader!r}")
            if v.human:
                raise InputError(source, f"{where}.follow", "a human car is not automated")
            if not (0.1 <= f.headway_s <= 5.0 and 0.0 <= f.standstill_m <= 1.0):
                raise InputError(source, f"{where}.follow", "headway_s must be in [0.1, 5] s "
                                 "and standstill_m in [0, 1] m")
        d = v.disturbance
        if d is not None and not (d.at_s >= 0.0 and d.for_s > 0.0 and 0.0 <= d.speed
                                  and 0.0 < d.decel <= 2.0):
            raise InputError(source, f"{where}.disturbance", "needs at_s ≥ 0, for_s > 0, "
                             "speed ≥ 0 and decel in (0, 2] m/s²")
        if v.physical and not spec.mocap.system:
            raise InputError(source, "mocap.system", "a physical vehicle needs a real mocap "
                             "system (motioncapture backend, e.g. vicon)")
    ids = {v.id for v in spec.vehicles}
    for i, d in enumerate(spec.drones):
        if d.deliver_to and d.deliver_to not in ids:
            raise InputError(source, f"drones[{i}].deliver_to", f"no vehicle {d.deliver_to!r}")
        if not d.id.isdigit() or not 1 <= int(d.id) <= 250:
            raise InputError(source, f"drones[{i}].id", "a drone id is its MAVLink system id, "
                             "1–250")
    used = {v.path for v in spec.vehicles}
    for u in unzoned(road.paths, road.zones, used):
        raise InputError(source, "vehicles", f"paths {u.a} and {u.b} meet ({u.kind}) at "
                         f"({u.x:.2f}, {u.y:.2f}) outside every control zone: cars there "
                         "could collide")
    try:
        Limits(spec.limits.vmin, spec.limits.vmax, spec.limits.umin, spec.limits.umax)
        Safety(spec.safety.gamma, spec.safety.rho)
    except ValueError as exc:
        raise InputError(source, "limits", str(exc)) from None
    check_speed_limits(road, spec.limits.vmin, spec.limits.vmax)
    if spec.duration_s <= 0 or spec.runs < 1 or spec.stage_m <= 0:
        raise InputError(source, "duration_s/runs/stage_m", "must be positive")
