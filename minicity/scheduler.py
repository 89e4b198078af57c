"""One thread that runs callbacks at given times: the clock behind injected delays."""

from __future__ import annotations

import heapq
import itertools
import logging
import threading
import time
from collections.abc import Callable
from typing import Any

log = logging.getLogger(__name__)


class Scheduler:
    """Runs `fn(*args)` at monotonic times; the thread starts with the first job.

    Jobs due at the same time run in the order they were added, so a fixed delay never
    reorders a stream by itself.
    """

    def __init__(self, name: str = "minicity-delay") -> None:
        self._name = name
        self._heap: list[tuple[float, int, Callable[..., Any], tuple[Any, ...]]] = []
        self._order = itertools.count()
        self._cv = threading.Condition()
        self._thread: threading.Thread | None = None
        self._closed = False

    def call_later(self, delay_s: float, fn: Callable[..., Any], *args: Any) -> None:
        self.call_at(time.monotonic() + delay_s, fn, *args)

    def call_at(self, when: float, fn: Callable[..., Any], *args: Any) -> None:
        with self._cv:
            if self._closed:
                return
            order = next(self._order)
            heapq.heappush(self._heap, (when, order, fn, args))
            if self._thread is None:
                self._thread = threading.Thread(target=self._run, name=self._name, daemon=True)
                self._thread.start()
            elif self._heap[0][1] == order:  # new earliest job: wake the thread to re-arm
                self._cv.notify()

    def pending(self) -> int:
        with self._cv:
            return len(self._heap)

    def close(self) -> None:
        """Stop the thread; jobs not yet due are dropped."""
        with self._cv:
            self._closed = True
            self._heap.clear()
            self._cv.notify()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)

    def _run(self) -> None:
        while True:
            with self._cv:
                while not self._closed and (not self._heap or self._heap[0][0] > time.monotonic()):
                    timeout = self._heap[0][0] - time.monotonic() if self._heap else None
                    self._cv.wait(timeout)
                if self._closed:
                    return
                _, _, fn, args = heapq.heappop(self._heap)
            try:
                fn(*args)
            except Exception:
                log.exception("delayed job %r failed", fn)
