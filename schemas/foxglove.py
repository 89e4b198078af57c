"""Foxglove's built-in message types, field for field (schema names `foxglove.*`).

Matching https://github.com/foxglove/foxglove-sdk schemas/jsonschema (copies in
../shared/foxglove-schemas/) lets Foxglove show recorded poses and scenes natively. These
types carry Foxglove's own `timestamp` instead of the minicity header.
"""

from __future__ import annotations

import enum
from typing import Annotated

import msgspec

Nsec = Annotated[int, msgspec.Meta(ge=0, le=999_999_999)]


class Time(msgspec.Struct):
    sec: Annotated[int, msgspec.Meta(ge=0)]
    nsec: Nsec

    @classmethod
    def from_ns(cls, ns: int) -> Time:
        return cls(ns // 1_000_000_000, ns % 1_000_000_000)


class Duration(msgspec.Struct):
    sec: int
    nsec: Nsec


class Vector3(msgspec.Struct):
    x: float
    y: float
    z: float


class Point3(msgspec.Struct):
    x: float
    y: float
    z: float


class Quaternion(msgspec.Struct):
    x: float
    y: float
    z: float
    w: float


class Pose(msgspec.Struct):
    position: Vector3
    orientation: Quaternion


class Color(msgspec.Struct):
    r: float
    g: float
    b: float
    a: float


class KeyValuePair(msgspec.Struct):
    key: str
    value: str


class PoseInFrame(msgspec.Struct):
    timestamp: Time
    frame_id: str
    pose: Pose


class FrameTransform(msgspec.Struct):
    timestamp: Time
    parent_frame_id: str
    child_frame_id: str
    translation: Vector3
    rotation: Quaternion


class FrameTransforms(msgspec.Struct):
    transforms: list[FrameTransform]


class SceneEntityDeletionType(enum.IntEnum):
    MATCHING_ID = 0
    ALL = 1


class LineType(enum.IntEnum):
    LINE_STRIP = 0
    LINE_LOOP = 1
    LINE_LIST = 2


class SceneEntityDeletion(msgspec.Struct):
    timestamp: Time
    type: SceneEntityDeletionType
    id: str


class ArrowPrimitive(msgspec.Struct):
    pose: Pose
    shaft_length: float
    shaft_diameter: float
    head_length: float
    head_diameter: float
    color: Color


class CubePrimitive(msgspec.Struct):
    pose: Pose
    size: Vector3
    color: Color


class SpherePrimitive(msgspec.Struct):
    pose: Pose
    size: Vector3
    color: Color


class CylinderPrimitive(msgspec.Struct):
    pose: Pose
    size: Vector3
    bottom_scale: float
    top_scale: float
    color: Color


class LinePrimitive(msgspec.Struct):
    type: LineType
    pose: Pose
    thickness: float
    scale_invariant: bool
    points: list[Point3]
    color: Color
    colors: list[Color]
    indices: list[Annotated[int, msgspec.Meta(ge=0)]]


class TriangleListPrimitive(msgspec.Struct):
    pose: Pose
    points: list[Point3]
    color: Color
    colors: list[Color]
    indices: list[Annotated[int, msgspec.Meta(ge=0)]]


class TextPrimitive(msgspec.Struct):
    pose: Pose
    billboard: bool
    font_size: float
    scale_invariant: bool
    color: Color
    text: str


class ModelPrimitive(msgspec.Struct):
    pose: Pose
    scale: Vector3
    color: Color
    override_color: bool
    url: str
    media_type: str
    data: bytes  # base64 in JSON, as Foxglove expects


class SceneEntity(msgspec.Struct):
    timestamp: Time
    frame_id: str
    id: str
    lifetime: Duration
    frame_locked: bool
    metadata: list[KeyValuePair]
    arrows: list[ArrowPrimitive]
    cubes: list[CubePrimitive]
    spheres: list[SpherePrimitive]
    cylinders: list[CylinderPrimitive]
    lines: list[LinePrimitive]
    triangles: list[TriangleListPrimitive]
    texts: list[TextPrimitive]
    models: list[ModelPrimitive]


class SceneUpdate(msgspec.Struct):
    deletions: list[SceneEntityDeletion]
    entities: list[SceneEntity]
