"""Small helpers the tests share: ports, waiting on a child's output, reading its JSON."""

from __future__ import annotations

import json
import socket
import time
from typing import Any

from minicity.supervisor import Child


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def wait_port(port: int, timeout_s: float = 10.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.02)
    raise TimeoutError(f"nothing listens on port {port}")


def wait_output(child: Child, text: str, timeout_s: float = 15.0) -> None:
    """Wait until `text` appears in the child's stdout (it prints a line when it is ready)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if text in child.stdout():
            return
        if child.returncode() is not None:
            raise AssertionError(f"{child.name} exited {child.returncode()}: {child.stderr_tail()}")
        time.sleep(0.02)
    raise TimeoutError(f"{child.name} did not print {text!r}: {child.stderr_tail()}")


def last_json(child: Child) -> dict[str, Any]:
    lines = [ln for ln in child.stdout().splitlines() if ln.startswith("{")]
    assert lines, f"{child.name} printed no JSON; stderr: {child.stderr_tail()}"
    return json.loads(lines[-1])


def wait_until(predicate: Any, timeout_s: float, interval_s: float = 0.01) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(interval_s)
    return bool(predicate())
