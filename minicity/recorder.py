"""`minicity record OUT.mcap`: every key under the prefix, and every liveliness change, to MCAP.

One channel per key with the message type's JSON Schema (Foxglove reads it natively); payloads
are stored as they came off the wire. log_time is the receive time (when the writer takes the
sample from Zenoh's queue, normally within a millisecond of arrival), publish_time the sender's
creation time from the message header, sequence its sequence number. One writer thread owns the
MCAP writer (it is not thread-safe), pulls samples from Zenoh's queue, and closes a zstd chunk at
least every `flush_s`, so after a `kill -9` the file is readable up to its last chunk.
"""

from __future__ import annotations

import argparse
import logging
import os
import queue
import socket
import sys
import threading
import time
from pathlib import Path
from typing import Any

import msgspec
from mcap.writer import CompressionType, Writer

from minicity.config import add_link_args, link_config
from minicity.link import Link
from minicity.shell import setup_logging, stop_event
from schemas import codec
from schemas.admin import LivelinessChange
from schemas.header import Stamped
from schemas.keys import ALIVE, Keys

log = logging.getLogger("minicity.recorder")

LIVELINESS_SCHEMA = "minicity.LivelinessChange"
_stamped = msgspec.json.Decoder(Stamped)


class Recorder:
    """Records a link to one MCAP file; a context manager (closing twice is safe)."""

    def __init__(
        self, link: Link, path: str | Path, flush_s: float = 0.5, chunk_size: int = 1 << 20
    ) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.messages = 0
        self.errors = 0
        self._link = link
        self._keys: Keys = link.keys
        self._flush_s = flush_s
        self._queue: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self._file = open(self.path, "wb")  # noqa: SIM115 — owned by the writer thread
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self._writer.start(profile="", library="minicity")
        self._writer.add_metadata(
            "minicity",
            {
                "prefix": link.keys.prefix,
                "started_ns": str(time.time_ns()),
                "host": socket.gethostname(),
                "command": " ".join(sys.argv),
            },
        )
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._closed = False
        self._stopping = threading.Event()
        self._raw = link.subscribe_raw(link.keys.everything())
        self._alive = link.watch_alive(self._on_alive)
        self._thread = threading.Thread(target=self._run, name="mcap-writer", daemon=True)
        self._thread.start()

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _on_alive(self, kind: str, id: str, alive: bool) -> None:
        now = time.time_ns()
        key = self._keys.key(ALIVE, kind=kind, id=id)
        self._queue.put((None, LivelinessChange(key, kind, id, alive, now), now))

    # The writer thread.
    def _run(self) -> None:
        next_flush = time.monotonic() + self._flush_s
        poll = self._raw.poll
        while not self._stopping.is_set():
            idle = True
            for _ in range(10_000):  # a burst, then look at the clock and the liveliness queue
                item = poll()
                if item is None:
                    break
                idle = False
                self._safe_write(*item)
            while True:
                try:
                    self._safe_write(*self._queue.get_nowait())
                except queue.Empty:
                    break
            if time.monotonic() >= next_flush:
                self._writer.flush()
                next_flush = time.monotonic() + self._flush_s
            if idle:
                time.sleep(0.001)

    def _safe_write(self, key: str | None, payload: Any, recv_ns: int) -> None:
        try:
            self._write(key, payload, recv_ns)
        except Exception:
            self.errors += 1
            log.exception("could not record a message on %s", key)

    def _write(self, key: str | None, payload: Any, recv_ns: int) -> None:
        if key is None:  # a liveliness change
            change: LivelinessChange = payload
            channel = self._channel(change.key, LivelinessChange, LIVELINESS_SCHEMA)
            self._writer.add_message(channel, recv_ns, codec.encode(change), change.stamp_ns, 0)
            self.messages += 1
            return
        topic = self._keys.topic_of(key)
        channel = self._channel(key, topic.type, topic.schema_name) if topic else self._channel(key)
        publish_ns, seq = recv_ns, 0
        try:
            stamped = _stamped.decode(payload)
            if stamped.header is not None:
                publish_ns, seq = stamped.header.stamp_ns, stamped.header.seq & 0xFFFFFFFF
            elif stamped.timestamp is not None:
                ts = stamped.timestamp
                publish_ns = ts.get("sec", 0) * 1_000_000_000 + ts.get("nsec", 0)
        except (msgspec.DecodeError, msgspec.ValidationError, TypeError):
            pass  # recorded as-is: the log keeps what was on the wire, garbage included
        self._writer.add_message(channel, recv_ns, payload, publish_ns, seq)
        self.messages += 1

    def _channel(self, key: str, message_type: Any = None, schema_name: str = "") -> int:
        channel = self._channels.get(key)
        if channel is None:
            schema_id = 0
            if message_type is not None:
                schema_id = self._schemas.get(schema_name, 0)
                if not schema_id:
                    schema_id = self._writer.register_schema(
                        schema_name, "jsonschema", codec.json_schema(message_type, schema_name)
                    )
                    self._schemas[schema_name] = schema_id
            channel = self._writer.register_channel(key, "json", schema_id)
            self._channels[key] = channel
        return channel

    @property
    def channels(self) -> int:
        return len(self._channels)

    def close(self) -> None:
        """Stop listening, write what is queued, then the summary, and close the file."""
        if self._closed:
            return
        self._closed = True
        self._stopping.set()
        self._thread.join()
        self._alive.close()
        while (item := self._raw.poll()) is not None:
            self._safe_write(*item)
        self._raw.close()
        while True:
            try:
                self._safe_write(*self._queue.get_nowait())
            except queue.Empty:
                break
        self._writer.finish()
        self._file.close()


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("out", metavar="OUT.mcap", help="file to write")
    parser.add_argument("--duration", type=float, metavar="S", help="stop after S seconds")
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
