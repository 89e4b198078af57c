"""Several cars in one process: how the fleet benchmark fits 50 cars on two cores.

In the lab each car's agent runs on the car's own computer, and each virtual car's hardware
in its own process; `--car 1,2,3` hosts several in one, each with its own link, bus and
thread, so they still meet on the link exactly as separate processes would.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

from minicity.errors import InputError


def car_ids(text: str) -> list[str]:
    """`7` or `1,2,3`: the cars one process hosts."""
    ids = [c.strip() for c in text.split(",")]
    if not all(ids) or len(set(ids)) != len(ids):
        raise InputError("--car", "", f"{text!r}: an id, or distinct ids separated by commas")
    return ids


def run_each(jobs: list[Callable[[], None]], stop: threading.Event) -> None:
    """Run every job in a thread of its own (the first in this one) until all end; the first
    that fails stops the others, and its exception is raised here (the process exits on it)."""
    errors: list[BaseException] = []

    def guarded(job: Callable[[], None]) -> None:
        try:
            job()
        except BaseException as exc:  # handed to the main thread, raised there
            errors.append(exc)
            stop.set()

    threads = [threading.Thread(target=guarded, args=(j,), daemon=True) for j in jobs[1:]]
    for t in threads:
        t.start()
    guarded(jobs[0])
    for t in threads:
        t.join()
    if errors:
        raise errors[0]
