"""A scenario's process faults, injected by the runner on the run's clock: SIGKILL, SIGSTOP
(a hang: connections stay open, only leases and heartbeats notice), and kill-then-restart.

Each injection is announced on the link (`admin/run`, command `fault`) so the recording says
when it happened; children killed on purpose are not crashes.
"""

from __future__ import annotations

import logging
import signal
from collections.abc import Callable
from dataclasses import dataclass

from mainframe.scenario import ProcessFault
from minicity.supervisor import Child, ProcessGroup

log = logging.getLogger("minicity.run")
NS = 1_000_000_000
MAINFRAME_GONE_S = 3.0  # [s] the run ends this long after its mainframe was killed


@dataclass(slots=True)
class _Pending:
    due_ns: int
    fault: ProcessFault
    step: str  # "inject", "resume" (SIGCONT) or "restart" (spawn again)


class ProcessFaultSchedule:
    """Injects `faults` into `children` (by name) relative to the run's `epoch_ns`."""

    def __init__(self, faults: list[ProcessFault], epoch_ns: int, group: ProcessGroup,
                 children: list[Child], announce: Callable[[str], None]) -> None:
        self.group = group
        self.children = children
        self.announce = announce
        self.pending = sorted((_Pending(epoch_ns + int(f.at_s * NS), f, "inject")
                               for f in faults), key=lambda p: p.due_ns)
        self.killed: set[int] = set()  # pids killed on purpose
        self.stopped: set[str] = set()  # SIGSTOPped, not yet resumed
        self.end_ns: int | None = None  # the mainframe is gone: when the run ends

    def expected(self, child: Child) -> bool:
        """Whether `child` is not running because a fault said so."""
        return child.pid in self.killed

    def step(self, now_ns: int) -> None:
        while self.pending and self.pending[0].due_ns <= now_ns:
            p = self.pending.pop(0)
            child = self._child(p.fault.process)
            if child is None:
                log.warning("process fault: no process %s in this run", p.fault.process)
                continue
            getattr(self, f"_{p.step}")(p, child, now_ns)
            self.pending.sort(key=lambda q: q.due_ns)

    def resume_all(self) -> None:
        """SIGCONT whatever is still stopped, so that teardown can end it."""
        for name in list(self.stopped):
            child = self._child(name)
            if child is not None and child.returncode() is None:
                child.popen.send_signal(signal.SIGCONT)
        self.stopped.clear()

    def restarting(self, name: str) -> bool:
        """Whether process `name` is down on purpose and due to start again."""
        return any(p.step == "restart" and p.fault.process == name for p in self.pending)

    def latest(self, name: str) -> Child | None:
        """Process `name`'s latest instance (a restart's, after one)."""
        return self._child(name)

    def last_words(self, name: str) -> str:
        """How process `name` ended: killed on purpose, or its exit code and last line."""
        child = self._child(name)
        if child is None or child.returncode() is None:
            return "running"
        if child.pid in self.killed:
            return "killed by the scenario's fault"
        tail = child.stderr_tail().strip().splitlines()
        return f"exit code {child.returncode()}" + (f": {tail[-1]}" if tail else "")

    def _child(self, name: str) -> Child | None:
        return next((c for c in reversed(self.children) if c.name == name), None)

    def _inject(self, p: _Pending, child: Child, now_ns: int) -> None:
        f = p.fault
        self.announce(f"{f.action} {f.process}")
        log.warning("process fault: %s %s (pid %d)", f.action, f.process, child.pid)
        if f.action == "stop":
            child.popen.send_signal(signal.SIGSTOP)
            self.stopped.add(child.name)
            self.pending.append(_Pending(now_ns + int(f.for_s * NS), f, "resume"))
            return
        self.killed.add(child.pid)
        child.popen.kill()
        child.popen.wait()
        if f.action == "restart":
            self.pending.append(_Pending(now_ns + int(f.for_s * NS), f, "restart"))
        elif f.process == "mainframe":
            self.end_ns = now_ns + int(MAINFRAME_GONE_S * NS)

    def _resume(self, p: _Pending, child: Child, now_ns: int) -> None:
        self.announce(f"resume {p.fault.process}")
        child.popen.send_signal(signal.SIGCONT)
        self.stopped.discard(child.name)

    def _restart(self, p: _Pending, child: Child, now_ns: int) -> None:
        self.announce(f"restart {p.fault.process}")
        log.warning("process fault: starting %s again", child.name)
        again = self.group.spawn(f"{child.name}-restarted", child.argv, env=child.env)
        again.name = child.name
        self.children.append(again)
