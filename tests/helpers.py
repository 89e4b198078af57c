"""Small helpers the tests share."""

from __future__ import annotations

import time
from typing import Any

from minicity.supervisor import Child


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
