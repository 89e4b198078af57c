"""`minicity run SCENARIO --out DIR [--mode hil|sim] [--seed N] [--runs K]`: an experiment.

hil (default): every part its own OS process on a private loopback network — a router, the
recorder, the mocap bridge, one emulator (virtual cars) and one agent per car, the mainframe.
The runner waits until all are alive, starts each run by fixing its epoch (the cars then start
on the scenario's schedule), shows progress, and tears everything down at the end, on Ctrl-C,
or when a process dies (reported with its exit code and stderr tail; the run is e-stopped).
sim: the same cores stepped in lockstep in this process, faster than real time.
Either way DIR gets run.mcap (every run), results.json, the plots, and a table is printed.
"""

from __future__ import annotations

import argparse
import json
import logging
import signal
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import msgspec

from lab import car_models
from lab.deployment import Site, site_of
from lab.localnet import LocalNet
from lab.process_faults import ProcessFaultSchedule
from lab.security import private_lab, write_lab
from lab.sim import DONE_HOLD_S, EPOCH_NS, LEAD_S, SimProc, SimRun, simulate
from mainframe.plots import plot_all
from mainframe.results import TRUTH_CHECK, compute, read_log
from mainframe.scenario import Scenario, VehicleSpec, load_scenario
from mainframe.world import World
from minicity import runlog
from minicity.arguments import Integer, in_file, out_dir
from minicity.errors import InputError, MinicityError
from minicity.faults import rule_under
from minicity.link import Link
from minicity.mcapwriter import McapWriter
from minicity.shell import setup_logging
from minicity.supervisor import Child, ProcessGroup
from schemas.admin import FaultRuleSet
from schemas.keys import ESTOP, FAULT_RULES, MAINFRAME_STATUS, RUN_CONTROL, Keys
from schemas.mainframe import MainframeStatus, RunControl
from schemas.vehicle import EStop
from vehicle_agent.bus import open_car_bus

log = logging.getLogger("minicity.run")
NS = 1_000_000_000
SPLIT_S = 600.0  # [s] a run's log starts a new part this often (runlog reads them as one)


class Watcher(Protocol):
    """What a hil run steps beside its process faults (a soak's changing fault rules, its
    memory samples): `begin` once the run's epoch is set, `step` every progress tick, `end`
    when the run is over (its processes still there)."""

    def begin(self, link: Link, epoch_ns: int, schedule: ProcessFaultSchedule,
              net: LocalNet) -> None: ...

    def step(self, now_ns: int) -> None: ...

    def end(self) -> None: ...


class RunFailedError(MinicityError):
    """A process died or the safety monitor stopped the run (`safety_stop`)."""

    def __init__(self, message: str, safety_stop: bool = False) -> None:
        super().__init__(message)
        self.safety_stop = safety_stop


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", help="scenario name (mainframe/scenarios/NAME.yaml) or file")
    parser.add_argument("--out", type=out_dir, required=True,
                        help="directory for run.mcap, results, plots")
    parser.add_argument("--mode", choices=["hil", "sim"],
                        default="hil")
    parser.add_argument("--seed", type=Integer(0), default=1,
                        help="first seed (run k uses seed + k)")
    parser.add_argument("--runs", type=Integer(1, 1000),
                        help="number of runs (default: the scenario's)")
    parser.add_argument("--variant", help="one of the scenario's variants (e.g. baseline)")
    parser.add_argument("--no-plots", action="store_true")
    parser.add_argument("--connect", metavar="ENDPOINT",
                        help="hil: join the Zenoh router there (a lab's) instead of starting a "
                             "private one on loopback")
    parser.add_argument("--prefix", default="minicity", help="key prefix of the run")
    parser.add_argument("--insecure", action="store_true",
                        help="hil: no credentials and no access control (by default every "
                             "process authenticates as itself and the router admits only "
                             "what its role may publish; files in DIR/logs/secure)")
    parser.add_argument("--credentials", metavar="DIR",
                        help="hil with --connect: the lab's files from `minicity secure`")
    parser.add_argument("--sites", type=in_file, metavar="FILE",
                        help="hil: the hosts of a deployment, as `minicity deploy` writes them "
                             "(JSON); every process starts on its host, a router per host")


def run(args: argparse.Namespace) -> int:
    setup_logging()
    scenario = load_scenario(args.scenario, args.variant)
    runs = args.runs or scenario.spec.runs
    if runs < 1:
        raise InputError("--runs", "", f"must be ≥ 1, got {runs}")
    seeds = [args.seed + k for k in range(runs)]
    out = Path(args.out)
    raise_on_sigterm()
    try:
        sites = _sites(args.sites) if args.sites else None
        report = experiment(scenario, seeds, out, args.mode, args.variant, args.connect,
                            args.prefix, plots=not args.no_plots,
                            credentials=_credentials(args, scenario, out, sites), sites=sites)
    except RunFailedError as exc:
        print(f"minicity run: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("minicity run: interrupted; every process stopped", file=sys.stderr)
        return 130
    print(table(report))
    print(f"\nwrote {out / 'results.json'}, {out / 'run.mcap'}"
          + ("" if args.no_plots else ", plots"))
    return 0


def _sites(path: str) -> list[Site]:
    try:
        return msgspec.json.decode(Path(path).read_bytes(), type=list[Site])
    except (OSError, msgspec.DecodeError) as exc:
        raise InputError(path, "", f"not a sites file of `minicity deploy`: {exc}") from None


def _credentials(args: argparse.Namespace, scenario: Scenario, out: Path,
                 sites: list[Site] | None = None) -> tuple[str, dict[str, Path]] | None:
    """(router endpoint, user → link config) for a secured hil run, or None."""
    if sites and not args.insecure:  # a deployment: a router per site, trusting each other
        home = site_of(sites, "runner", "main")
        endpoint = home.endpoint if home else sites[0].endpoint
        tls = endpoint.startswith("tls/")  # `minicity deploy` chose: TLS unless --insecure
        return endpoint, write_lab(scenario, out / "logs" / "secure", endpoint, args.prefix,
                                   sites, tls)
    if args.credentials:
        if not args.connect:
            raise InputError("--credentials", "", "needs --connect (the lab's router)")
        files = {p.stem: p for p in Path(args.credentials).glob("*.yaml")}
        if "runner-main" not in files:
            raise InputError(args.credentials, "", "no runner-main.yaml: not a directory "
                             "written by `minicity secure`")
        return args.connect, files
    if args.insecure or args.mode == "sim" or args.connect:
        return None  # a lab's router (--connect) has its own: --credentials DIR
    return private_lab(scenario, out / "logs" / "secure", args.prefix)


def experiment(scenario: Scenario, seeds: list[int], out: Path, mode: str,
               variant: str | None = None, connect: str | None = None,
               prefix: str = "minicity", plots: bool = True,
               keep_going: bool = False,
               credentials: tuple[str, dict[str, Path]] | None = None,
               sites: list[Site] | None = None, per_process: int = 1,
               watchers: tuple[Watcher, ...] = ()) -> dict[str, Any]:
    """Run `scenario` once per seed into `out` (run.mcap, results.json, plots) and return the
    report (hil: `watchers` stepped with every run). A run stopped by the safety monitor
    raises RunFailedError, unless `keep_going`: then it is scored from its log like any other
    and named in the report's `stopped` list (a fault campaign wants to know what a stopped
    run did, and to go on with the next)."""
    car_models.check(scenario)
    out.mkdir(parents=True, exist_ok=True)
    mcap = out / "run.mcap"
    runlog.remove(mcap)  # an earlier experiment's log: a recorder would continue it
    stopped: list[str] = []
    if mode == "sim":
        windows = [s.window for s in run_sim(scenario, seeds, out, mcap, variant, prefix)]
    else:
        windows = _run_hil(scenario, seeds, out, mcap, variant, connect, prefix,
                           stopped if keep_going else None, credentials, sites, per_process,
                           watchers)
    results = [compute(scenario, read_log(mcap, prefix, a, b), mode, seed)
               for seed, (a, b) in zip(seeds, windows, strict=True)]
    report = _aggregate(results)
    report["car_model"] = car_models.label(scenario)
    if keep_going:
        report["stopped"] = stopped
    (out / "results.json").write_text(json.dumps(report, indent=2))
    if plots:
        plot_all(scenario, mcap, windows, results, out, prefix)
    return report


_TERMINATED = threading.Event()


def raise_on_sigterm() -> None:
    """SIGTERM as Ctrl-C, and Ctrl-C heard even when the runner was started with it ignored (a
    background job of a shell without job control). An exception raised where Python ignores
    exceptions (a fork handler while a child is spawned, a finalizer) is lost, so the waiting
    loops also check the flag."""

    def on_term(_sig: int, _frame: object) -> None:
        _TERMINATED.set()
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, on_term)
    signal.signal(signal.SIGINT, on_term)


# --- sim --------------------------------------------------------------------------------------
def run_sim(scenario: Scenario, seeds: list[int], out: Path, mcap: Path, variant: str | None,
            prefix: str) -> list[SimRun]:
    """Every run in turn, each on a network and virtual clock of its own, into one log."""
    sims = []
    logs = out / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    with McapWriter(mcap, Keys(prefix), metadata={"mode": "sim"}) as log_file:
        for k, seed in enumerate(seeds):
            epoch = EPOCH_NS + k * 3600 * NS  # runs an hour apart on the virtual clock
            t = time.perf_counter()
            mocap_cfg = logs / f"mocap-run{k + 1}.json"
            mocap_cfg.write_text(json.dumps(mocap_config(scenario, seed)))
            procs = run_processes(scenario, World(scenario, 0), seed, mocap_cfg, logs, k + 1,
                                  variant)
            sims.append(simulate(scenario, seed, k + 1, epoch, log_file,
                                 [SimProc(p.name, p.args) for p in procs], prefix))
            log.info("sim run %d/%d (seed %d): %.1f s of wall time", k + 1, len(seeds), seed,
                     time.perf_counter() - t)
    return sims


# --- hil --------------------------------------------------------------------------------------
def _run_hil(scenario: Scenario, seeds: list[int], out: Path, mcap: Path,
             variant: str | None, connect: str | None, prefix: str,
             stopped: list[str] | None = None,
             credentials: tuple[str, dict[str, Path]] | None = None,
             sites: list[Site] | None = None,
             per_process: int = 1,
             watchers: tuple[Watcher, ...] = ()) -> list[tuple[int, int]]:
    """Every run in turn; a run the safety monitor stops raises, or with `stopped` given is
    noted there (its reason) and the next run goes on."""
    for v in scenario.spec.vehicles:  # a physical car's bus must be there: fail fast
        if v.physical:
            open_car_bus(v.id, v.can_interface, v.can_channel).shutdown()
    windows = []
    logs = out / "logs"
    endpoint, files = credentials or (None, None)
    with LocalNet(logs, prefix=prefix, join=connect, endpoint=endpoint,
                  credentials=files, sites=sites) as net:
        rec = recorder_process(mcap)
        recorder: Child | None = None
        with Link(net.config_for("runner", "main"), "runner", "main",
                  follow_faults=False) as link:
            for k, seed in enumerate(seeds):
                if recorder is None or recorder.returncode() is not None:
                    # the first run, or the last one's recorder went (restarted within it,
                    # in its group): a recorder for this run, continuing the log
                    recorder = net.start(net.group, rec.name, rec.kind, rec.id, *rec.args)
                    _wait_alive(link, {("recorder", "rec")}, [recorder], 20)
                t_from = time.time_ns()
                try:
                    windows.append(_hil_run(net, link, scenario, k + 1, seed, logs, variant,
                                            len(seeds), per_process, recorder, watchers))
                except RunFailedError as exc:
                    if stopped is None or not exc.safety_stop:
                        raise
                    log.warning("run %d: %s", k + 1, exc)
                    stopped.append(f"seed {seed}: {exc}")
                    windows.append((t_from, time.time_ns()))
        if recorder is not None and recorder.returncode() is None:
            recorder.popen.send_signal(signal.SIGINT)
            net.group.wait(recorder, 60)
    return windows


def _hil_run(net: LocalNet, link: Link, scenario: Scenario, k: int, seed: int, logs: Path,
             variant: str | None, total: int, per_process: int,
             recorder: Child, watchers: tuple[Watcher, ...] = ()) -> tuple[int, int]:
    world = World(scenario, 0)  # where each car waits (the mainframe computes the same)
    mocap_cfg = logs / f"mocap-run{k}.json"
    mocap_cfg.write_text(json.dumps(mocap_config(scenario, seed)))
    t_from = time.time_ns()
    with ProcessGroup(logs / f"run{k}", env=net.env) as group:
        procs = run_processes(scenario, world, seed, mocap_cfg, logs, k, variant, per_process)
        children = [net.start(group, p.name, p.kind, p.id, *p.args) for p in procs]
        want = set().union(*(p.alive for p in procs))
        # every process imports and opens its link at once: on two cores that takes ~0.5 s
        # of the machine each, and the full fleet has 124 of them
        _wait_alive(link, want, children, max(60.0, 1.0 * len(want)))
        epoch = time.time_ns() + int((LEAD_S - world.first_start_s) * NS)
        control = link.publisher(RUN_CONTROL)
        estop = link.publisher(ESTOP)
        status: list[MainframeStatus] = []
        link.subscribe(MAINFRAME_STATUS, status.append)
        control.wait_matched(5)
        if link_rules := car_models.link_rules(scenario):  # in every process, from the epoch
            rules = link.publisher(FAULT_RULES)
            rules.wait_matched(5)
            rules.put(FaultRuleSet(rules.header(), version=epoch // 1_000_000, epoch_ns=epoch,
                                   rules=[rule_under(r, link.keys.prefix) for r in link_rules]))
        control.put(RunControl(control.header(), "start", k, seed, epoch))
        schedule = ProcessFaultSchedule(
            scenario.process_faults, epoch, group, [recorder, *children],
            lambda what: control.put(RunControl(control.header(), "fault", k, seed, epoch,
                                                reason=what)))
        for w in watchers:
            w.begin(link, epoch, schedule, net)
        try:
            _progress(scenario, epoch, status, children, k, total, schedule, watchers)
        except RunFailedError:
            estop.put(EStop(estop.header(), True, "runner: run failed"))
            raise
        finally:
            schedule.resume_all()
            for w in watchers:
                w.end()
            control.put(RunControl(control.header(), "stop", k, seed, epoch))
    return t_from, time.time_ns()


@dataclass(frozen=True, slots=True)
class Proc:
    """One process of a run: its name in the logs, `kind/id` on the link (the first of `ids`
    when it hosts several cars), its arguments."""

    name: str
    kind: str
    id: str
    args: tuple[str, ...]
    ids: tuple[str, ...] = ()  # every id it answers as (a fleet host): (id,) when empty

    @property
    def alive(self) -> set[tuple[str, str]]:
        """The liveliness tokens that say it is up."""
        return {(self.kind, i) for i in self.ids or (self.id,)}


def recorder_process(mcap: Path) -> Proc:
    """The recorder, started once for every run of an experiment. A long run's log is split
    every `SPLIT_S`: the MCAP writer keeps an index entry per chunk (one every 0.5 s) for the
    file's summary, so its memory grows with the part (docs/reliability.md, the soak), and a
    part's end lets it go."""
    return Proc("recorder", "recorder", "rec", ("record", str(mcap), "--id", "rec",
                                                "--split-duration", f"{SPLIT_S:g}"))


def run_processes(scenario: Scenario, world: World, seed: int, mocap_cfg: Path, logs: Path,
                  k: int, variant: str | None = None, per_process: int = 1) -> list[Proc]:
    """Every process run `k` starts, the mainframe last (it sees the others come up).
    `per_process` > 1 (the fleet benchmark) hosts that many virtual cars' agents in one
    process, and their emulators in another."""
    spec = scenario.spec
    road = scenario.road.source
    procs = [Proc("mocap", "mocap", "mocap", ("mocap", str(mocap_cfg), "--id", "mocap"))]
    alone = [v for v in spec.vehicles if v.physical or v.human or per_process == 1]
    v2v = ("--v2v",) if any(v.follow is not None for v in spec.vehicles) else ()
    for v in alone:
        i = spec.vehicles.index(v)
        cav = world.cavs[v.id]
        if not v.physical:
            procs.append(Proc(f"emulator{v.id}", "emulator", v.id, (
                "emulator", "--car", v.id, "--map", road, "--path", v.path,
                "--s", f"{cav.stage_s:.6f}", "--seed", str(seed * 1000 + i),
                "--car-model", scenario.car_model(v))))
        bus = ("--can-interface", v.can_interface, "--can-channel", v.can_channel) \
            if v.physical and v.can_interface and v.can_channel else ()
        seat = ("--station", f"st{v.id}") if v.human else ()
        procs.append(Proc(f"agent{v.id}", "agent", v.id,
                          ("agent", "--car", v.id, "--map", road, *bus, *seat, *v2v)))
        if v.human:  # the scripted human at its station, pulling away at its start time
            procs.append(Proc(f"station{v.id}", "station", f"st{v.id}", (
                "drive", "--car", v.id, "--station", f"st{v.id}", "--map", road,
                "--input", "script", "--headless", "--path", v.path,
                "--seed", str(seed * 1000 + i), "--scenario", scenario.name,
                "--start-s", f"{(cav.start_ns - world.epoch_ns) / NS:.3f}", *_driver(v),
                *_give_way(spec.vehicles, v),
                "--session-out", str(logs / f"session-run{k}-car{v.id}.mcap"))))
    hosted = [v for v in spec.vehicles if v not in alone]
    for j in range(0, len(hosted), per_process):
        group = hosted[j:j + per_process]
        ids = tuple(v.id for v in group)
        name = f"{ids[0]}-{ids[-1]}"
        procs.append(Proc(f"emulators{name}", "emulator", ids[0], (
            "emulator", "--car", ",".join(ids), "--map", road,
            "--path", ",".join(v.path for v in group),
            "--s", ",".join(f"{world.cavs[v.id].stage_s:.6f}" for v in group),
            "--seed", str(seed * 1000 + j),
            "--car-model", ",".join(scenario.car_model(v) for v in group)), ids))
        procs.append(Proc(f"agents{name}", "agent", ids[0],
                          ("agent", "--car", ",".join(ids), "--map", road, *v2v), ids))
    for i, d in enumerate(spec.drones):
        procs.append(Proc(f"drone{d.id}", "emulator", f"drone{d.id}", (
            "drone-emulator", "--drone", d.id, "--x", str(d.x), "--y", str(d.y),
            "--seed", str(seed * 1000 + 500 + i))))
        procs.append(Proc(f"aerial{d.id}", "aerial", d.id, ("aerial-agent", "--drone", d.id)))
    mf_args = ("--truth", *(("--variant", variant) if variant else ()))
    procs.append(Proc("mainframe", "mainframe", "main",
                      ("mainframe", scenario.source, *mf_args)))
    return procs


def mocap_config(scenario: Scenario, seed: int) -> dict[str, Any]:
    """The mocap bridge's config for a run: emulated bodies, and for a digital twin the
    physical ones from the real system (source `mixed`)."""
    m = scenario.spec.mocap
    twin = any(v.physical for v in scenario.spec.vehicles)
    bodies = []
    for v in scenario.spec.vehicles:
        body: dict[str, Any] = {"id": f"car{v.id}"}
        if twin:
            body["origin"] = "physical" if v.physical else "virtual"
        if v.physical:
            body["name"] = m.names.get(v.id, f"car{v.id}")
        bodies.append(body)
    bodies += [{"id": f"drone{d.id}", "max_speed": 3.0, **({"origin": "virtual"} if twin else {})}
               for d in scenario.spec.drones]
    cfg: dict[str, Any] = {
        "bodies": bodies,
        "source": "mixed" if twin else "emulated",
        "rate_hz": m.rate_hz,
        "emulation": {"noise": {"position_mm": m.noise_mm, "yaw_deg": m.noise_deg},
                      "latency_ms": m.latency_ms, "seed": seed, **car_models.camera(scenario)},
        "viz": {"rate_hz": m.viz_hz},
    }
    if twin:
        cfg["system"] = {"type": m.system, "hostname": m.hostname, "options": m.options}
    return cfg


def _wait_alive(link: Link, want: set[tuple[str, str]], children: list[Child],
                timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while not want <= link.alive():
        _check_children(children)
        if time.monotonic() > deadline:
            missing = ", ".join(f"{k}/{i}" for k, i in sorted(want - link.alive()))
            raise RunFailedError(f"not alive after {timeout_s:.0f} s: {missing}")
        time.sleep(0.1)


def _check_children(children: list[Child],
                    schedule: ProcessFaultSchedule | None = None) -> None:
    if _TERMINATED.is_set():
        raise KeyboardInterrupt
    for c in children:
        rc = c.returncode()
        if rc is not None and not (schedule and schedule.expected(c)):
            raise RunFailedError(f"{c.name} exited with code {rc}:\n{c.stderr_tail()}")


def _recorder_lost(schedule: ProcessFaultSchedule) -> bool:
    """The run's recorder is not running and not about to start again."""
    rec = schedule.latest("recorder")
    return rec is not None and rec.returncode() is not None and not schedule.restarting(
        "recorder")


def _progress(scenario: Scenario, epoch: int, status: list[MainframeStatus],
              children: list[Child], k: int, total: int,
              schedule: ProcessFaultSchedule, watchers: tuple[Watcher, ...] = ()) -> None:
    """Until every CAV is done (or the duration is up, or the mainframe was killed): a
    progress line from the mainframe; the scenario's process faults on their schedule."""
    deadline = epoch + int(scenario.spec.duration_s * NS)
    tty = sys.stderr.isatty()
    last_line = 0.0
    done_since: float | None = None
    lost_recorder = False
    while time.time_ns() < min(deadline, schedule.end_ns or deadline):
        schedule.step(time.time_ns())
        for w in watchers:
            w.step(time.time_ns())
        _check_children(children, schedule)
        if not lost_recorder and _recorder_lost(schedule):
            why = schedule.last_words("recorder")
            if scenario.spec.on_recorder_loss == "stop":
                raise RunFailedError(f"run {k} stopped: the recorder is gone ({why}) and the "
                                     "scenario does not run unrecorded (on_recorder_loss)")
            lost_recorder = True
            log.warning("run %d: the recorder is gone (%s); running on unrecorded "
                        "(on_recorder_loss: run_on)", k, why)
        st = status[-1] if status else None
        if st is not None and st.stopped:
            raise RunFailedError(f"run {k} stopped by the safety monitor: {st.reason}",
                                 safety_stop=True)
        if st is not None and st.done >= st.total:
            done_since = done_since or time.monotonic()
            if time.monotonic() - done_since > DONE_HOLD_S:
                break
        if st is not None and (tty or time.monotonic() - last_line > 5.0):
            last_line = time.monotonic()
            zones = " ".join(f"{z}:{c}" for z, c in sorted(st.zones.items())) or "-"
            line = (f"run {k}/{total} t={st.t_s:6.1f} s  in zones {zones}  plans {st.plans}  "
                    f"done {st.done}/{st.total}")
            print(("\r" + line + "   ") if tty else line, end="" if tty else "\n",
                  file=sys.stderr, flush=True)
        time.sleep(0.2)
    if tty:
        print(file=sys.stderr)


def _give_way(vehicles: list[VehicleSpec], v: VehicleSpec) -> tuple[str, ...]:
    """The other human cars, whom a scripted human gives way to (driver_station/
    right_of_way.py)."""
    others = [o.id for o in vehicles if o.human and o.id != v.id]
    return ("--give-way-to", ",".join(others)) if others else ()


def _driver(v: VehicleSpec) -> tuple[str, ...]:
    """A human car's driver model (its scenario's `driver:`) as the station's options."""
    d = v.driver
    if d is None:
        return ()
    out: list[str] = []
    for name in ("v0", "reaction_s", "steer_delay_s", "speed_noise", "gap_noise",
                 "gap_accept_s", "replay"):
        if (x := getattr(d, name)) is not None:
            out += ["--" + name.replace("_", "-"), str(x)]
    return tuple(out)


# --- results ----------------------------------------------------------------------------------
def _aggregate(results: list[dict[str, Any]]) -> dict[str, Any]:
    if len(results) == 1:
        return results[0]
    first = results[0]
    summaries = [r["summary"] for r in results]
    summary = {**combine(summaries), "measured_by": first["summary"].get("measured_by")}
    truths = [s["truth"] for s in summaries if "truth" in s]
    if len(truths) == len(summaries):  # the emulators' view of every run, combined alike
        summary["truth"] = {k: v for k, v in combine(truths).items() if k in TRUTH_CHECK}
    report: dict[str, Any] = {
        "scenario": first["scenario"], "mode": first["mode"], "controller": first["controller"],
        "seed": first["seed"], "seeds": [r["seed"] for r in results],
        "vehicles": [{**v, "seed": r["seed"]} for r in results for v in r["vehicles"]],
        "summary": summary,
        "runs": [{"seed": r["seed"], "summary": r["summary"],
                  **({"delivery": r["delivery"]} if "delivery" in r else {})} for r in results],
    }
    clocks: dict[str, float] = {}
    for r in results:
        for host, ms in r.get("clock_offsets_ms", {}).items():
            clocks[host] = max(clocks.get(host, 0.0), ms)
    if clocks:
        report["clock_offsets_ms"] = clocks
    if "delivery" in first:
        ds = [r["delivery"] for r in results]
        errors = [d["rendezvous_error_m"] for d in ds if d["rendezvous_error_m"] is not None]
        report["delivery"] = {
            "success": all(d["success"] for d in ds),
            "rendezvous_error_m": max(errors, default=None),
            "wait_s": min((d["wait_s"] for d in ds if d["wait_s"] is not None), default=None),
            "flight_s": max((d["flight_s"] for d in ds if d["flight_s"] is not None),
                            default=None),
        }
    return report


def combine(summaries: list[dict[str, Any]]) -> dict[str, Any]:
    """One summary of several runs' summaries: extremes, means, RMS and sums as each fits."""
    def values(key: str) -> list[float]:
        return [s[key] for s in summaries if s.get(key) is not None]

    def mean(key: str) -> float | None:
        return sum(values(key)) / len(values(key)) if values(key) else None

    def rms(vals: list[float]) -> float | None:
        return (sum(v * v for v in vals) / len(vals)) ** 0.5 if vals else None

    return {
        "vmin": min(values("vmin"), default=None),
        "vavg": mean("vavg"),
        "exit_time_rmse_pct": rms(values("exit_time_rmse_pct")),
        "stops": sum(values("stops")),
        "collisions": sum(values("collisions")),
        "min_gap_m": min(values("min_gap_m"), default=None),
        "plan_us_mean": mean("plan_us_mean"),
        "plan_us_max": max(values("plan_us_max"), default=None),
        "energy_planned": mean("energy_planned"),
        "energy_actual": mean("energy_actual"),
        "speed_error_max": max(values("speed_error_max"), default=None),
        "u_abs_max": max(values("u_abs_max"), default=None),
        "messages_recorded": sum(values("messages_recorded")),
        "duration_s": sum(values("duration_s")),
        "completed": sum(values("completed")),
        "throughput_per_min": mean("throughput_per_min"),
        "mean_travel_time_s": mean("mean_travel_time_s"),
        "mean_delay_s": mean("mean_delay_s"),
        "stops_all": sum(values("stops_all")),
        "energy_all_mean": mean("energy_all_mean"),
        **{k: max(values(k), default=None) for k in ("limit_excess_max",
                                                     "amplification_ratio")
           if any(k in s for s in summaries)},
        **({k: min(values(k), default=None) for k in ("human_gap_min_m",
            "human_following_gap_min_m")} if any("human_gap_min_m" in s for s in summaries)
           else {}),
    }


def table(report: dict[str, Any]) -> str:
    """The paper's Table 1, one row per run, plus what the paper does not report."""
    runs = report.get("runs") or [{"seed": report["seed"], "summary": report["summary"]}]

    def f(x: Any, spec: str) -> str:
        return "-" if x is None else format(x, spec)

    head = (f"{report['scenario']} ({report['mode']}, {report['controller']})\n"
            f"{'run':>4} {'seed':>5} {'vmin m/s':>9} {'vavg m/s':>9} {'exit RMSE %':>12} "
            f"{'stops':>6} {'collisions':>11} {'min gap m':>10} {'plan µs mean/max':>17} "
            f"{'J mm²/s³ plan/act':>18}")
    rows = []
    for i, r in enumerate(runs, 1):
        s = r["summary"]
        rows.append(f"{i:>4} {r['seed']:>5} {f(s['vmin'], '.3f'):>9} {f(s['vavg'], '.3f'):>9} "
                    f"{f(s['exit_time_rmse_pct'], '.2f'):>12} {s['stops']:>6} "
                    f"{s['collisions']:>11} {f(s['min_gap_m'], '.3f'):>10} "
                    f"{f(s['plan_us_mean'], '.0f'):>8}/{f(s['plan_us_max'], '.0f'):<8} "
                    f"{f(_mm(s.get('energy_planned')), '.2f'):>9}/"
                    f"{f(_mm(s.get('energy_actual')), '.2f'):<8}")
    s = report["summary"]
    if s.get("measured_by") == "mocap" and "truth" in s:
        t = s["truth"]
        rows.append(f"measured from the mocap poses; the emulators' truth gives vmin "
                    f"{f(t['vmin'], '.3f')}, exit RMSE {f(t['exit_time_rmse_pct'], '.2f')} %, "
                    f"{t['collisions']} collisions, min gap {f(t['min_gap_m'], '.3f')} m")
    return "\n".join([head, *rows])


def _mm(j: float | None) -> float | None:
    """J = ½∫u² dt in mm²/s³ (a pass's is a few thousandths of a m²/s³)."""
    return None if j is None else j * 1e6
