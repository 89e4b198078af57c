"""`minicity record OUT.mcap`: every key under the prefix, and every liveliness change, to MCAP.

One channel per key with the message type's JSON Schema (Foxglove reads it natively); payloads
are stored as they came off the wire. log_time is the receive time (when the writer takes the
sample from Zenoh's queue, normally within a millisecond of arrival), publish_time the sender's
creation time from the message header, sequence its sequence number. One writer thread owns the
MCAP writer (it is not thread-safe), pulls samples from Zenoh's queue, and closes a zstd chunk at
least every `flush_s`, so after a `kill -9` the file is readable up to its last chunk. On a
transport without threads (sim) each sample is written as it is delivered, at virtual time.

A log is never overwritten: started on a path that holds one, the recorder continues the run in
its next part (minicity.runlog: `run.mcap`, `run.1.mcap`, …), and `split_bytes`/`split_s` start
a new part as a file grows past a size or an age. A write that fails (a full disk) ends the
recording: one line says so, the file stays readable up to its last chunk, the process exits 1
— a run does not go on unrecorded unless its scenario says so.
"""

from __future__ import annotations

import argparse
import logging
import os
import queue
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

from minicity import runlog
from minicity.arguments import Real, out_file
from minicity.config import add_link_args, link_config
from minicity.link import Link, RawSubscription
from minicity.mcaplog import McapLog
from minicity.mcapwriter import McapWriter
from minicity.shell import setup_logging, stop_event
from schemas.admin import LivelinessChange
from schemas.keys import ALIVE, Keys

log = logging.getLogger("minicity.recorder")


class Recorder:
    """Records a link to one MCAP file; a context manager (closing twice is safe)."""

    def __init__(self, link: Link, path: str | Path, flush_s: float = 0.5,
                 chunk_size: int = 1 << 20, into: McapLog | McapWriter | None = None,
                 split_bytes: int | None = None, split_s: float | None = None,
                 on_failure: Callable[[OSError], None] | None = None) -> None:
        """`into`: write into this open log instead of a file of its own (a sim experiment's
        runs, one network each, into one file); it stays open after `close`. `on_failure`:
        told (from the writer thread) when a write fails and the recording ends."""
        self.base = Path(path)
        self.path = runlog.next_part(path) if into is None else Path(path)
        self.errors = 0
        self.failure: OSError | None = None
        self.written: list[Path] = [self.path]  # this recorder's parts
        self._keys: Keys = link.keys
        self._clock = link.clock
        self._flush_s = flush_s
        self._chunk_size = chunk_size
        self._split_bytes, self._split_s = split_bytes, split_s
        self._on_failure = on_failure
        self._messages_before = 0  # in the parts closed by a split
        self._own_log = into is None
        self._log: McapLog | McapWriter = McapLog(self.path, link.keys, chunk_size) \
            if into is None else into
        self._part_since = time.monotonic()
        self._queue: queue.SimpleQueue[tuple[LivelinessChange, int]] = queue.SimpleQueue()
        self._closed = False
        self._stopping = threading.Event()
        self._thread: threading.Thread | None = None
        if link.transport.threaded:
            self._raw: RawSubscription | None = link.subscribe_raw(link.keys.everything())
            self._thread = threading.Thread(target=self._run, name="mcap-writer", daemon=True)
        else:  # one thread already (sim): each sample written as it is delivered
            self._raw = None
            self._direct = link.transport.observe(link.keys.everything(), self._on_sample)
        self._alive = link.watch_alive(self._on_alive)
        if self._thread is not None:
            self._thread.start()

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def messages(self) -> int:
        return self._messages_before + self._log.messages

    @property
    def channels(self) -> int:
        return self._log.channels

    def _on_alive(self, kind: str, id: str, alive: bool) -> None:
        now = self._clock.now_ns()
        key = self._keys.key(ALIVE, kind=kind, id=id)
        change = LivelinessChange(key, kind, id, alive, now)
        if self._thread is not None:
            self._queue.put((change, now))
        elif self.failure is None:
            try:
                self._log.write_liveliness(change, now)
            except OSError as exc:
                self._fail(exc)

    def _on_sample(self, key: str, payload: bytes) -> None:
        if self.failure is not None:
            return
        try:
            self._write(key, payload, self._clock.now_ns())
        except OSError as exc:
            self._fail(exc)

    # The writer thread.
    def _run(self) -> None:
        assert self._raw is not None
        next_flush = time.monotonic() + self._flush_s
        poll = self._raw.poll
        try:
            while not self._stopping.is_set():
                idle = True
                for _ in range(10_000):  # a burst, then the clock and the liveliness queue
                    item = poll()
                    if item is None:
                        break
                    idle = False
                    self._write(*item)
                self._drain_liveliness()
                if time.monotonic() >= next_flush:
                    self._log.flush()
                    self._maybe_split()
                    next_flush = time.monotonic() + self._flush_s
                if idle:
                    time.sleep(0.001)
        except OSError as exc:
            self._fail(exc)

    def _maybe_split(self) -> None:
        """A new part once this one is past its size or age (it is closed whole first)."""
        if not self._own_log or not (
                (self._split_bytes and self._log.size >= self._split_bytes)
                or (self._split_s and time.monotonic() - self._part_since >= self._split_s)):
            return
        self._log.close()
        self._messages_before += self._log.messages
        self.path = runlog.next_part(self.base)
        self._log = McapLog(self.path, self._keys, self._chunk_size)
        self._part_since = time.monotonic()
        self.written.append(self.path)
        log.info("recording continues in %s", self.path)

    def _fail(self, exc: OSError) -> None:
        """A write failed: the recording ends here, its file kept readable."""
        self.failure = exc
        self._stopping.set()
        self._log.abandon()
        if self._on_failure is not None:
            self._on_failure(exc)

    def _write(self, key: str, payload: bytes, recv_ns: int) -> None:
        try:
            self._log.write(key, payload, recv_ns)
        except OSError:
            raise  # the file, not the message: the recording cannot go on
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
        try:
            if self._raw is not None:
                while self.failure is None and (item := self._raw.poll()) is not None:
                    self._write(*item)
            if self.failure is None:
                self._drain_liveliness()
                if self._own_log:
                    self._log.close()
        except OSError as exc:
            self._fail(exc)
        finally:
            if self._raw is not None:
                self._raw.close()
            else:
                self._direct.close()


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("out", type=out_file, metavar="OUT.mcap",
                        help="file to write (holding a log already: its next part)")
    parser.add_argument("--duration", type=Real(above=0), metavar="S", help="stop after S seconds")
    parser.add_argument("--split-size", type=Real(above=0), metavar="MB",
                        help="start a new part once a part is this large")
    parser.add_argument("--split-duration", type=Real(above=0), metavar="S",
                        help="start a new part once a part is this old")
    parser.add_argument("--id", default=f"rec{os.getpid()}", help="process id on the link")
    add_link_args(parser)


def run(args: argparse.Namespace) -> int:
    setup_logging()
    stop = stop_event()
    split = round(args.split_size * 1e6) if args.split_size else None
    with Link(link_config(args), "recorder", args.id) as link:
        try:
            rec = Recorder(link, args.out, split_bytes=split, split_s=args.split_duration,
                           on_failure=lambda _exc: stop.set())
        except OSError as exc:  # not even the file's header could be written
            sys.stderr.write(f"minicity record: error: {args.out}: {exc.strerror or exc}\n")
            return 1
        with rec:
            link.ready()
            log.info("recording %s/** to %s", link.keys.prefix, rec.path)
            stop.wait(args.duration)
        if rec.failure is not None:
            sys.stderr.write(f"minicity record: error: {rec.path}: "
                             f"{rec.failure.strerror or rec.failure}: the recording stopped "
                             f"after {rec.messages} messages (readable up to the last chunk)\n")
            return 1
        log.info("recorded %d messages on %d channels in %s", rec.messages, rec.channels,
                 ", ".join(str(p) for p in rec.written))
    return 0
