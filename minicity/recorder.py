"""`minicity record OUT.mcap`: every key under the prefix, and every liveliness change, to MCAP.

One channel per key with the message type's JSON Schema (Foxglove reads it natively); payloads
are stored as they came off the wire. log_time is the receive time (when the writer takes the
sample from Zenoh's queue, normally within a millisecond of arrival), publish_time the sender's
creation time from the message header, sequence its sequence number. One writer thread owns the
MCAP writer (it is not thread-safe), pulls samples from Zenoh's queue, and closes a zstd chunk at
least every `flush_s`, so after a `kill -9` the file is readable up to its last chunk. On a
transport without threads (sim) each sample is written as it is delivered, at virtual time.
"""

from __future__ import annotations

import argparse
import logging
import os
import queue
import threading
import time
from pathlib import Path

from minicity.arguments import Real, out_file
from minicity.config import add_link_args, link_config
from minicity.link import Link, RawSubscription
from minicity.mcaplog import McapLog
from minicity.shell import setup_logging, stop_event
from schemas.admin import LivelinessChange
from schemas.keys import ALIVE, Keys

log = logging.getLogger("minicity.recorder")



class Recorder:
    """Records a link to one MCAP file; a context manager (closing twice is safe)."""

    def __init__(self, link: Link, path: str | Path, flush_s: float = 0.5,
                 chunk_size: int = 1 << 20, into: McapLog | None = None) -> None:
        """`into`: write into this open log instead of a file of its own (a sim experiment's
        runs, one network each, into one file); it stays open after `close`."""
        self.path = Path(path)
        self.errors = 0
        self._keys: Keys = link.keys
        self._clock = link.clock
        self._flush_s = flush_s
        self._own_log = into is None
        self._log = McapLog(self.path, link.keys, chunk_size) if into is None else into
        self._queue: queue.SimpleQueue[tuple[LivelinessChange, int]] = queue.SimpleQueue()
        self._closed = False
        self._stopping = threading.Event()
        self._thread: threading.Thread | None = None
        if link.transport.threaded:
            self._raw: RawSubscription | None = link.subscribe_raw(link.keys.everything())
            self._thread = threading.Thread(target=self._run, name="mcap-writer", daemon=True)
        else:  # one thread already (sim): each sample written as it is delivered
            self._raw = None
            self._direct = link.transport.subscribe(link.keys.everything(), self._on_sample)
        self._alive = link.watch_alive(self._on_alive)
        if self._thread is not None:
            self._thread.start()

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def messages(self) -> int:
        return self._log.messages

    @property
    def channels(self) -> int:
        return self._log.channels

    def _on_alive(self, kind: str, id: str, alive: bool) -> None:
        now = self._clock.now_ns()
        key = self._keys.key(ALIVE, kind=kind, id=id)
        change = LivelinessChange(key, kind, id, alive, now)
        if self._thread is None:
            self._log.write_liveliness(change, now)
        else:
            self._queue.put((change, now))

    def _on_sample(self, key: str, payload: bytes) -> None:
        self._write(key, payload, self._clock.now_ns())

    # The writer thread.
    def _run(self) -> None:
        assert self._raw is not None
        next_flush = time.monotonic() + self._flush_s
        poll = self._raw.poll
        while not self._stopping.is_set():
            idle = True
            for _ in range(10_000):  # a burst, then look at the clock and the liveliness queue
                item = poll()
                if item is None:
                    break
                idle = False
                self._write(*item)
            self._drain_liveliness()
            if time.monotonic() >= next_flush:
                self._log.flush()
                next_flush = time.monotonic() + self._flush_s
            if idle:
                time.sleep(0.001)

    def _write(self, key: str, payload: bytes, recv_ns: int) -> None:
        try:
            self._log.write(key, payload, recv_ns)
        except Exception:
            self.errors += 1
            log.exception("could not record a message on %s", key)

    def _drain_liveliness(self) -> None:
        while True:
            try:
                change, now = self._queue.get_nowait()
            except queue.Empty:
                return
            self._log.write_liveliness(change, now)

    def close(self) -> None:
        """Stop listening, write what is queued, then the summary, and close the file."""
        if self._closed:
            return
        self._closed = True
        self._stopping.set()
        if self._thread is not None:
            self._thread.join()
        self._alive.close()
        if self._raw is not None:
            while (item := self._raw.poll()) is not None:
                self._write(*item)
            self._raw.close()
        else:
            self._direct.close()
        self._drain_liveliness()
        if self._own_log:
            self._log.close()


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("out", type=out_file, metavar="OUT.mcap", help="file to write")
    parser.add_argument("--duration", type=Real(above=0), metavar="S", help="stop after S seconds")
    parser.add_argument("--id", default=f"rec{os.getpid()}", help="process id on the link")
    add_link_args(parser)


def run(args: argparse.Namespace) -> int:
    setup_logging()
    stop = stop_event()
    with Link(link_config(args), "recorder", args.id) as link:
        with Recorder(link, args.out) as rec:
            link.ready()
            log.info("recording %s/** to %s", link.keys.prefix, args.out)
            stop.wait(args.duration)
        log.info("recorded %d messages on %d channels to %s", rec.messages, rec.channels, args.out)
    return 0
