"""An MCAP file of minicity traffic: one channel per key, with its message type's JSON Schema.

Used by the recorder (what came off the wire) and by the lockstep simulator (what its parts
said to each other), so every run leaves the same kind of log and the same code reads it.
publish_time is the message's creation time (its header, or a Foxglove timestamp), sequence
its header's sequence number; a payload that is not ours is stored as it is.
"""

from __future__ import annotations

import socket
import sys
import time
from pathlib import Path
from typing import Any, BinaryIO

import msgspec
from mcap.writer import CompressionType, Writer

from schemas import codec
from schemas.admin import LivelinessChange
from schemas.header import Stamped
from schemas.keys import Keys

LIVELINESS_SCHEMA = "minicity.LivelinessChange"
_stamped = msgspec.json.Decoder(Stamped)


class McapLog:
    """A writer of one MCAP file (not thread-safe: one thread writes); a context manager."""

    def __init__(self, path: str | Path, keys: Keys, chunk_size: int = 1 << 20,
                 metadata: dict[str, str] | None = None) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.keys = keys
        self.messages = 0
        self._file: BinaryIO = open(self.path, "wb")  # noqa: SIM115 — closed in close()
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self._writer.start(profile="", library="minicity")
        self._writer.add_metadata("minicity", {
            "prefix": keys.prefix,
            "started_ns": str(time.time_ns()),
            "host": socket.gethostname(),
            "command": " ".join(sys.argv),
            **(metadata or {}),
        })
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._closed = False

    def __enter__(self) -> McapLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def channels(self) -> int:
        return len(self._channels)

    def write(self, key: str, payload: bytes, log_ns: int) -> None:
        """One message as it was sent on `key`."""
        channel = self._channels.get(key)
        if channel is None:
            topic = self.keys.topic_of(key)
            channel = self._channel(key, topic.type, topic.schema_name) if topic \
                else self._channel(key)
        publish_ns, seq = log_ns, 0
        try:
            stamped = _stamped.decode(payload)
            if stamped.header is not None:
                publish_ns, seq = stamped.header.stamp_ns, stamped.header.seq & 0xFFFFFFFF
            elif stamped.timestamp is not None:
                ts = stamped.timestamp
                publish_ns = ts.get("sec", 0) * 1_000_000_000 + ts.get("nsec", 0)
        except (msgspec.DecodeError, msgspec.ValidationError, TypeError):
            pass  # kept as it came: the log holds what was on the wire, garbage included
        self._writer.add_message(channel, log_ns, payload, publish_ns, seq)
        self.messages += 1

    def write_liveliness(self, change: LivelinessChange, log_ns: int) -> None:
        channel = self._channel(change.key, LivelinessChange, LIVELINESS_SCHEMA)
        self._writer.add_message(channel, log_ns, codec.encode(change), change.stamp_ns, 0)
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
    def size(self) -> int:
        """[bytes] written to the file so far (whole chunks; the open one is in memory)."""
        return self._file.tell()

    def flush(self) -> None:
        """Close the current chunk and push it to the file (readable after a kill -9)."""
        self._writer.flush()

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._writer.finish()
        self._file.close()

    def abandon(self) -> None:
        """Close the file without writing more (the disk is full, a write failed): it stays
        readable up to its last whole chunk (minicity.runlog reads it so)."""
        if self._closed:
            return
        self._closed = True
        try:
            self._file.close()
        except OSError:
            pass  # what the buffer held could not be written either
