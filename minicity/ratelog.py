"""Rate-limited logging: bad input on the wire is logged, but never floods the log."""

from __future__ import annotations

import logging
import threading
import time


class RateLimitedLog:
    """Logs the first occurrence of each kind of event, then at most one line per interval
    saying how many were suppressed in between."""

    def __init__(self, logger: logging.Logger, interval_s: float = 5.0) -> None:
        self._logger = logger
        self._interval = interval_s
        self._state: dict[str, list[float]] = {}  # kind → [last logged (monotonic), suppressed]
        self._lock = threading.Lock()

    def warning(self, kind: str, message: str, *args: object) -> None:
        now = time.monotonic()
        with self._lock:
            state = self._state.get(kind)
            if state is not None and now - state[0] < self._interval:
                state[1] += 1
                return
            suppressed = int(state[1]) if state else 0
            self._state[kind] = [now, 0]
        if suppressed:
            message += f" (+{suppressed} more since last report)"
        self._logger.warning(message, *args)
