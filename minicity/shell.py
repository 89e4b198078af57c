"""What every minicity process shell shares: logging, and stopping cleanly on a signal."""

from __future__ import annotations

import logging
import signal
import sys
import threading


def setup_logging(verbose: bool = False) -> None:
    logging.basicConfig(
        level=logging.DEBUG if verbose else logging.INFO,
        format="%(asctime)s %(levelname).1s %(name)s: %(message)s",
        stream=sys.stderr,
    )


def stop_event() -> threading.Event:
    """An event set by SIGINT or SIGTERM, so a process finishes its files before exiting."""
    stop = threading.Event()

    def on_signal(signum: int, _frame: object) -> None:
        stop.set()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    return stop
