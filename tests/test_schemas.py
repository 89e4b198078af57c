"""Message types round-trip, match Foxglove's schemas field for field, and keys come from one
registry."""

from __future__ import annotations

import json
import typing
from pathlib import Path

import msgspec
import pytest

from schemas import codec, foxglove, keys
from schemas.admin import FaultRule, FaultRuleSet, GilbertElliott, LinkReport, RuleCounters
from schemas.header import Header
from schemas.vehicle import (
    EStop,
    ManualCommand,
    MocapPose,
    SpeedRef,
    StopRef,
    TrajectoryRef,
    TruthPose,
    VehicleStatus,
)

DATA = Path(__file__).parent / "data" / "foxglove"
H = Header("agent/7", 3, 1_700_000_000_123_456_789)

EXAMPLES = [
    TruthPose(H, "car7", 1.0, -0.5, 0.3, v=0.4),
    MocapPose(H, "car7", 12, 1_700_000_000_000_000_000, 1.0, 2.0, 0.0, 0.0, 0.0, 0.0, 1.0),
    TrajectoryRef(H, 1, 2, "P1", 0.0, 10, 20, -0.001, 0.02, 0.4, 0.0),
    SpeedRef(H, 1, 2, "P1", 0.3),
    StopRef(H, 1, "P1", stop_s=3.2, reason="no plan"),
    VehicleStatus(H, "7", "auto", "P1", 1.0, 0.4, 0.01, -0.02, ["pose_stale"], 10, 5, 0),
    ManualCommand(H, "7", "st1", 0.3, 0.1, True, "manual"),
    EStop(H, True, "collision"),
    FaultRuleSet(H, 3, 5, [FaultRule(key="m/**", burst=GilbertElliott(0.1, 0.5))]),
    LinkReport(H, "agent/7", 42, 3, 5, None, [RuleCounters("m/**", 10)], []),
]


@pytest.mark.parametrize("msg", EXAMPLES, ids=lambda m: type(m).__name__)
def test_round_trip(msg):
    encoded = codec.encode(msg)
    assert codec.decode(encoded, type(msg)) == msg


def test_references_decode_as_one_tagged_union():
    for ref in EXAMPLES[2:5]:
        assert codec.decode(codec.encode(ref), keys.REFERENCE.type) == ref


def test_non_finite_and_wrong_values_are_rejected():
    good = msgspec.json.decode(codec.encode(EXAMPLES[0]))
    for field, value in [("x", None), ("x", "1"), ("x", 1e999), ("body", "a/b"), ("body", "")]:
        bad = {**good, field: value}
        raw = json.dumps(bad, allow_nan=True).replace("Infinity", "1e999").encode()
        with pytest.raises(msgspec.ValidationError):
            codec.decode(raw, TruthPose)


def _shape(schema: dict, defs: dict) -> object:
    """A schema reduced to what must match: property names, required, types, nesting."""
    if "$ref" in schema:
        return _shape(defs[schema["$ref"].split("/")[-1]], defs)
    if "anyOf" in schema:  # msgspec's int enums
        schema = schema["anyOf"][0]
    if "oneOf" in schema:  # Foxglove's enums: a list of consts
        return ("enum", sorted(o["const"] for o in schema["oneOf"]))
    if "enum" in schema:
        return ("enum", sorted(schema["enum"]))
    t = schema.get("type")
    if t == "object":
        props = schema.get("properties", {})
        return (
            "object",
            {k: _shape(v, defs) for k, v in props.items()},
            sorted(schema.get("required", props)),
        )
    if t == "array":
        return ("array", _shape(schema["items"], defs))
    if t == "string" and schema.get("contentEncoding") == "base64":
        return "bytes"
    return t


@pytest.mark.parametrize(
    "name, cls",
    [
        ("PoseInFrame", foxglove.PoseInFrame),
        ("FrameTransform", foxglove.FrameTransform),
        ("FrameTransforms", foxglove.FrameTransforms),
        ("SceneUpdate", foxglove.SceneUpdate),
    ],
)
def test_foxglove_types_match_field_for_field(name, cls):
    theirs = json.loads((DATA / f"{name}.json").read_text())
    ours = json.loads(codec.json_schema(cls, f"foxglove.{name}"))
    assert ours["title"] == theirs["title"] == f"foxglove.{name}"
    assert _shape(ours, ours.get("$defs", {})) == _shape(theirs, {})


def test_foxglove_time_and_bytes_encode_as_foxglove_expects():
    t = foxglove.Time.from_ns(1_700_000_000_123_456_789)
    assert msgspec.json.decode(codec.encode(t)) == {"sec": 1_700_000_000, "nsec": 123_456_789}
    ident = foxglove.Quaternion(0, 0, 0, 1)
    model = foxglove.ModelPrimitive(
        foxglove.Pose(foxglove.Vector3(0, 0, 0), ident), foxglove.Vector3(1, 1, 1),
        foxglove.Color(1, 1, 1, 1), False, "", "model/gltf-binary", b"\x00\x01",
    )
    assert msgspec.json.decode(codec.encode(model))["data"] == "AAE="
    deletion = foxglove.SceneEntityDeletion(t, foxglove.SceneEntityDeletionType.ALL, "")
    assert msgspec.json.decode(codec.encode(deletion))["type"] == 1


def test_every_topic_has_a_named_schema():
    names = set()
    for topic in keys.TOPICS:
        schema = json.loads(codec.json_schema(topic.type, topic.schema_name))
        assert schema["title"] == topic.schema_name
        names.add(topic.schema_name)
    assert len(names) == len(keys.TOPICS)


def test_registry_builds_and_recognises_keys_under_any_prefix():
    k = keys.Keys("lab/exp1")
    key = k.key(keys.REFERENCE, car="7")
    assert key == "lab/exp1/vehicle/7/reference"
    assert k.match(key) == (keys.REFERENCE, {"car": "7"})
    assert k.expr(keys.STATUS) == "lab/exp1/vehicle/*/status"
    assert k.expr(keys.ALIVE, kind="agent") == "lab/exp1/alive/agent/*"
    assert k.topic_of("lab/exp1/mocap/car3") is keys.MOCAP
    assert k.topic_of("minicity/mocap/car3") is None  # another experiment's key
    assert k.topic_of(k.key(keys.ALIVE, kind="agent", id="7")) is None  # a token, not a topic
    assert k.relative(key) == "vehicle/7/reference"
    for bad in ("a/b", "*", "**", "x y", "", "$x"):
        with pytest.raises(ValueError):
            k.key(keys.REFERENCE, car=bad)
    with pytest.raises(ValueError):
        k.key(keys.REFERENCE)  # missing parameter
    with pytest.raises(ValueError):
        keys.Keys("bad prefix")


def test_every_topic_type_carries_a_header_or_a_foxglove_timestamp():
    for topic in keys.TOPICS:
        for cls in typing.get_args(topic.type) or (topic.type,):
            fields = set(cls.__struct_fields__)
            assert "header" in fields or "timestamp" in fields or topic.schema_name.startswith(
                "foxglove."
            ), cls
