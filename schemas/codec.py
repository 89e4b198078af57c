"""Encoding, decoding and JSON Schema for every message type.

JSON is the wire format: msgspec encodes and validates it in about a microsecond, and JSON with
JSON Schema is an MCAP encoding Foxglove reads natively, so the recorder stores payloads as-is.
"""

from __future__ import annotations

import functools
import json
from typing import Any

import msgspec

_encoder = msgspec.json.Encoder()


def encode(msg: Any) -> bytes:
    return _encoder.encode(msg)


@functools.cache
def decoder(message_type: Any) -> msgspec.json.Decoder[Any]:
    """A validating decoder for one message type (cached: build once, use per message)."""
    return msgspec.json.Decoder(message_type)


def decode(payload: bytes, message_type: Any) -> Any:
    """Decode and validate; raises msgspec.DecodeError/ValidationError naming the field."""
    return decoder(message_type).decode(payload)


@functools.cache
def json_schema(message_type: Any, name: str) -> bytes:
    """A self-contained JSON Schema titled `name`, top level inlined with "type": "object".

    Foxglove recognises its built-in types by that title, and its WebSocket wants the top-level
    schema inline rather than behind a `$ref`.
    """
    schema = msgspec.json.schema(message_type)
    defs = schema.pop("$defs", {})
    ref = schema.get("$ref", "")
    if ref.startswith("#/$defs/"):
        schema = defs.pop(ref.removeprefix("#/$defs/"))
    schema["title"] = name
    if defs:
        schema["$defs"] = defs
    return json.dumps(schema, sort_keys=True).encode()
