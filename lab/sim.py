"""`minicity run … --mode sim`: every process of a run in this one, on a virtual clock.

The same process list as in hil (`lab.runner.run_processes`): each process's arguments are
parsed by its own command's parser, and its command's `start(args, host, stack)` — the code
`minicity agent`, `minicity emulator`, … run — is called with a node of one in-process network
(`minicity.host.Host.sim`), so every shell runs as it does in hil: the agents' step rule, the
emulators' physics and truth, the bridge's camera model, plausibility and health, the
mainframe's CAV shells and coordinators, the recorder. Messages move through the in-process
transport (fault rules and all), CAN frames and MAVLink datagrams through in-process buses and
sockets, as events of one virtual clock: a run repeats exactly, faster than real time. A
process fault acts on a node: kill (its calls and declarations vanish), stop/continue (its
calls wait), restart (a fresh start of the same command).
"""

from __future__ import annotations

import importlib
import logging
from collections.abc import Callable
from contextlib import ExitStack
from dataclasses import dataclass

from lab import car_models
from lab.cli import COMMANDS, build_parser
from lab.process_faults import MAINFRAME_GONE_S
from mainframe.scenario import ProcessFault, Scenario
from mainframe.world import World
from minicity.clock import NS, VirtualClock
from minicity.config import LinkConfig
from minicity.errors import InputError
from minicity.faults import rule_under
from minicity.host import Host
from minicity.inprocess import Network
from minicity.inprocess_can import CanChannels
from minicity.inprocess_udp import Datagrams
from minicity.mcapwriter import McapWriter
from minicity.recorder import Recorder
from schemas.admin import FaultRuleSet
from schemas.keys import FAULT_RULES, MAINFRAME_STATUS, RUN_CONTROL
from schemas.mainframe import MainframeStatus, RunControl

log = logging.getLogger("minicity.sim")
EPOCH_NS = 1_800_000_000 * NS  # the virtual clock's first run's t = 0 (a fixed date: runs repeat)
BOOT_NS = 500_000_000  # from the processes' start to the runner's start command
LEAD_S = 1.5  # [s] between the start command and the first car's start (hil's too)
DONE_HOLD_S = 1.0  # [s] every CAV done this long: the run ends (hil's too)
# the commands whose shells run on a virtual clock (each module's `start`)
SIM_COMMANDS = frozenset({"emulator", "agent", "mocap", "mainframe", "drone-emulator",
                          "aerial-agent", "drive"})


@dataclass(frozen=True, slots=True)
class SimProc:
    """A process of the run as sim starts it: its node name and its command line."""

    name: str
    argv: tuple[str, ...]


def refuse(scenario: Scenario, procs: list[SimProc]) -> None:
    """One line naming the scenario's field when a part of it cannot run on a virtual clock."""
    for i, v in enumerate(scenario.spec.vehicles):
        if v.physical:
            raise InputError(scenario.source, f"vehicles[{i}].physical", "a physical car "
                             "drives in real time: run hil")
    for i, f in enumerate(scenario.spec.faults):
        if f.get("process") == "recorder":
            raise InputError(scenario.source, f"faults[{i}].process", "in sim the recorder "
                             "writes the run's log inside this process: its faults run in hil")
    for p in procs:
        if p.argv[0] not in SIM_COMMANDS:
            raise InputError(scenario.source, "vehicles", f"--mode sim cannot run {p.name} "
                             f"(`minicity {p.argv[0]}` has no shell on a virtual clock): "
                             "run hil")


class SimRun:
    """One run: its network and clock, its processes, the recorder into `log`, the runner's
    commands; `run()` returns its window on the virtual clock."""

    def __init__(self, scenario: Scenario, seed: int, run: int, epoch_ns: int, log_file: McapWriter,
                 procs: list[SimProc], prefix: str) -> None:
        self.scenario = scenario
        self.seed = seed
        self.run_number = run
        self.epoch_ns = epoch_ns
        self.procs = {p.name: p for p in procs}
        self.prefix = prefix
        first = World(scenario, 0).first_start_s
        self.boot_ns = epoch_ns - round((LEAD_S - first) * NS) - BOOT_NS
        self.clock = VirtualClock(self.boot_ns)
        self.net = Network(self.clock)
        self.can = CanChannels(self.clock)
        self.udp = Datagrams(self.clock)
        self.stacks: dict[str, ExitStack] = {}
        self.started: dict[str, object] = {}  # process → what its `start` returned (its shells)
        self.status: MainframeStatus | None = None
        self.done_since: int | None = None
        self.end_ns = epoch_ns + round(scenario.spec.duration_s * NS)
        self.window = (0, 0)
        self._stack = ExitStack()
        cfg = LinkConfig(prefix=prefix)
        rec = self._stack.enter_context(
            Host.sim(self.net, self.can, "recorder").link(cfg, "recorder", "rec"))
        self._stack.enter_context(Recorder(rec, log_file.path, into=log_file))
        self.runner = self._stack.enter_context(
            Host.sim(self.net, self.can, "runner").link(cfg, "runner", "main",
                                                        follow_faults=False))
        self.runner.subscribe(MAINFRAME_STATUS, self._on_status)

    def _on_status(self, st: MainframeStatus) -> None:
        self.status = st
        if st.done >= st.total:
            self.done_since = self.done_since or self.clock.now_ns()

    def _finished(self) -> bool:
        now = self.clock.now_ns()
        return now >= self.end_ns or (self.done_since is not None
                                      and now - self.done_since > DONE_HOLD_S * NS)

    def start(self, name: str) -> None:
        """Start process `name` on a fresh node (its first start, or a restart)."""
        argv = [*self.procs[name].argv, "--prefix", self.prefix]
        args = build_parser(argv).parse_args(argv)  # the command's own parser
        module = importlib.import_module(COMMANDS[argv[0]][0])
        stack = ExitStack()
        self.stacks[name] = stack
        self.started[name] = module.start(args, Host.sim(self.net, self.can, name, self.udp),
                                          stack)

    def run(self) -> tuple[int, int]:
        """Boot every process, start the run at its epoch, step until every CAV is done (and
        a second more) or the duration is up; the run's window on the virtual clock."""
        try:
            for name in self.procs:
                self.start(name)
            self.clock.run_until(self.clock.now_ns() + BOOT_NS)
            control = self.runner.publisher(RUN_CONTROL)
            if link_rules := car_models.link_rules(self.scenario):
                rules = self.runner.publisher(FAULT_RULES)
                rules.put(FaultRuleSet(rules.header(), version=self.epoch_ns // 1_000_000,
                                       epoch_ns=self.epoch_ns,
                                       rules=[rule_under(r, self.prefix) for r in link_rules]))
            control.put(RunControl(control.header(), "start", self.run_number, self.seed,
                                   self.epoch_ns))
            for f in self.scenario.process_faults:
                self.clock.call_at(self.epoch_ns + round(f.at_s * NS), self._inject, f,
                                   lambda what: control.put(RunControl(
                                       control.header(), "fault", self.run_number, self.seed,
                                       self.epoch_ns, reason=what)))
            self.clock.run_until(self.end_ns, stop=self._finished)
            control.put(RunControl(control.header(), "stop", self.run_number, self.seed,
                                   self.epoch_ns))
            self.clock.run_until(self.clock.now_ns() + 100_000_000)  # the stop is recorded
            return self.boot_ns, self.clock.now_ns()
        finally:
            for stack in reversed(list(self.stacks.values())):
                stack.close()
            self._stack.close()

    def _inject(self, f: ProcessFault, announce: Callable[[str], None]) -> None:
        announce(f"{f.action} {f.process}")
        log.warning("process fault: %s %s", f.action, f.process)
        if f.action == "stop":
            self.net.pause(f.process)
            self.clock.call_after(f.for_s, self._resume, f.process, announce)
            return
        self.net.kill(f.process)
        self.stacks.pop(f.process).close()
        if f.action == "restart":
            self.clock.call_after(f.for_s, self._restart, f.process, announce)
        elif f.process == "mainframe":
            self.end_ns = min(self.end_ns, self.clock.now_ns() + round(MAINFRAME_GONE_S * NS))

    def _resume(self, name: str, announce: Callable[[str], None]) -> None:
        announce(f"resume {name}")
        self.net.resume(name)

    def _restart(self, name: str, announce: Callable[[str], None]) -> None:
        announce(f"restart {name}")
        log.warning("process fault: starting %s again", name)
        self.start(name)


def simulate(scenario: Scenario, seed: int, run: int, epoch_ns: int, log_file: McapWriter,
             procs: list[SimProc], prefix: str) -> SimRun:
    """One run of `scenario` in sim, done (its `window` on the virtual clock)."""
    refuse(scenario, procs)
    sim = SimRun(scenario, seed, run, epoch_ns, log_file, procs, prefix)
    sim.window = sim.run()
    return sim
