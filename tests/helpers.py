"""Small helpers the tests share."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from typing import Any

from minicity.supervisor import Child

# Hypothesis: `ci` (the default, what `make test` runs) is derandomized, so a landing never
# depends on luck; `explore` (MINICITY_HYPOTHESIS=explore) draws new cases, ten times as many.
HYPOTHESIS_PROFILE = os.environ.get("MINICITY_HYPOTHESIS", "ci")
EXPLORE_SCALE = 10


def examples(n: int) -> int:
    """A property test's budget: n examples in CI, EXPLORE_SCALE × n when exploring."""
    return n * EXPLORE_SCALE if HYPOTHESIS_PROFILE == "explore" else n


def minicity(*args: str, timeout: float = 300,
             env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    """`minicity ARGS…` run to its end in a fresh interpreter, output captured."""
    return subprocess.run([sys.executable, "-m", "lab.cli", *args], capture_output=True,
                          text=True, timeout=timeout, env={**os.environ, **(env or {})})


def wait_output(child: Child, text: str, timeout_s: float = 15.0) -> None:
    child.wait_output(text, timeout_s)


def last_json(child: Child) -> dict[str, Any]:
    return child.last_json()


def wait_until(predicate: Any, timeout_s: float, interval_s: float = 0.01) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(interval_s)
    return bool(predicate())
