"""Child processes that cannot outlive their parent, stopped together, crashes reported.

Every child gets PR_SET_PDEATHSIG(SIGKILL), so even a `kill -9` of the supervisor leaves no
orphan; `stop()` sends SIGTERM (processes finish their files), then SIGKILL after a grace time.
Each child's stdout and stderr go to files, so a crash can be reported with its stderr tail.
"""

from __future__ import annotations

import ctypes
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

_PR_SET_PDEATHSIG = 1


def die_with_parent() -> None:
    """preexec_fn: the child gets SIGKILL when its parent dies, however it dies."""
    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)


def minicity_argv(*args: str) -> list[str]:
    """argv that runs a minicity subcommand with this interpreter (no PATH needed)."""
    return [sys.executable, "-m", "lab.cli", *args]


@dataclass
class Child:
    name: str
    argv: list[str]
    popen: subprocess.Popen[bytes]
    stdout_path: Path
    stderr_path: Path
    expected_exit: bool = False
    env: dict[str, str] | None = None  # its own variables on top of the group's

    @property
    def pid(self) -> int:
        return self.popen.pid

    def returncode(self) -> int | None:
        return self.popen.poll()

    def stdout(self) -> str:
        return self.stdout_path.read_text(errors="replace")

    def wait_output(self, text: str, timeout_s: float = 15.0) -> None:
        """Wait until `text` appears on the child's stdout (processes print a line when ready)."""
        deadline = time.monotonic() + timeout_s
        while text not in self.stdout():
            if self.returncode() is not None:
                raise RuntimeError(f"{self.name} exited {self.returncode()}: {self.stderr_tail()}")
            if time.monotonic() > deadline:
                raise TimeoutError(f"{self.name} did not print {text!r}: {self.stderr_tail()}")
            time.sleep(0.02)

    def last_json(self) -> dict[str, Any]:
        """The last JSON object the child printed on a line of its own."""
        lines = [ln for ln in self.stdout().splitlines() if ln.startswith("{")]
        if not lines:
            raise RuntimeError(f"{self.name} printed no JSON: {self.stderr_tail()}")
        return dict(json.loads(lines[-1]))

    def stderr_tail(self, lines: int = 15) -> str:
        text = self.stderr_path.read_text(errors="replace") if self.stderr_path.exists() else ""
        return "\n".join(text.splitlines()[-lines:])


class ProcessGroup:
    """Starts and stops a set of child processes; a context manager (stopping twice is safe)."""

    def __init__(self, log_dir: str | Path | None = None, env: dict[str, str] | None = None):
        self._tmp = None if log_dir else tempfile.TemporaryDirectory(prefix="minicity-")
        self.log_dir = Path(log_dir or self._tmp.name)  # type: ignore[union-attr]
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.env = {**os.environ, **(env or {})}
        self.children: list[Child] = []

    def __enter__(self) -> ProcessGroup:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None

    def spawn(
        self,
        name: str,
        argv: Sequence[str],
        env: dict[str, str] | None = None,
        expected_exit: bool = False,
    ) -> Child:
        """Start `argv`; `expected_exit` marks a child that finishes on its own (not a crash)."""
        out = self.log_dir / f"{name}.out"
        err = self.log_dir / f"{name}.err"
        with open(out, "wb") as fo, open(err, "wb") as fe:
            popen = subprocess.Popen(
                list(argv),
                stdout=fo,
                stderr=fe,
                stdin=subprocess.DEVNULL,
                env={**self.env, **(env or {})},
                preexec_fn=die_with_parent,
            )
        child = Child(name, list(argv), popen, out, err, expected_exit, env)
        self.children.append(child)
        return child

    def crashed(self) -> list[Child]:
        """Children that exited while they were meant to keep running, or with an error."""
        out = []
        for c in self.children:
            rc = c.returncode()
            if rc is not None and (rc != 0 or not c.expected_exit):
                out.append(c)
        return out

    def wait(self, child: Child, timeout_s: float) -> int:
        """Wait for a child to finish; kill it and raise TimeoutError if it takes too long."""
        try:
            return child.popen.wait(timeout_s)
        except subprocess.TimeoutExpired:
            child.popen.kill()
            child.popen.wait()
            raise TimeoutError(f"{child.name} did not finish in {timeout_s} s") from None

    def stop(self, grace_s: float = 5.0) -> None:
        """SIGTERM every running child, SIGKILL those still running after `grace_s`."""
        running = [c for c in self.children if c.returncode() is None]
        for c in running:
            try:
                c.popen.send_signal(signal.SIGTERM)
            except ProcessLookupError:
                pass
        deadline = time.monotonic() + grace_s
        for c in running:
            try:
                c.popen.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                c.popen.kill()
                c.popen.wait()
