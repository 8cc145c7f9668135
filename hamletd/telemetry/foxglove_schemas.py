"""JSON schemas of the Foxglove well-known messages hamletd logs, under their exact names.

Foxglove recognises a channel by its schema name (``foxglove.SceneUpdate``,
``foxglove.FrameTransform``, ``foxglove.FrameTransforms``) and encoding (``jsonschema``); the schema text below follows the
published field names and types (https://docs.foxglove.dev/docs/visualization/message-schemas),
limited to the primitives hamletd draws.
"""

from __future__ import annotations

import json

SCENE_UPDATE = "foxglove.SceneUpdate"
FRAME_TRANSFORM = "foxglove.FrameTransform"
FRAME_TRANSFORMS = "foxglove.FrameTransforms"


def _obj(title: str, props: dict, required: list[str] | None = None) -> dict:
    return {"title": title, "type": "object", "properties": props, "required": required or list(props)}


_NUM = {"type": "number"}
_INT = {"type": "integer"}
_STR = {"type": "string"}
_BOOL = {"type": "boolean"}
_TIME = _obj("time", {"sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}})
_DURATION = _obj("duration", {"sec": _INT, "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}})
_VECTOR3 = _obj("foxglove.Vector3", {"x": _NUM, "y": _NUM, "z": _NUM})
_POINT3 = _obj("foxglove.Point3", {"x": _NUM, "y": _NUM, "z": _NUM})
_QUATERNION = _obj("foxglove.Quaternion", {"x": _NUM, "y": _NUM, "z": _NUM, "w": _NUM})
_POSE = _obj("foxglove.Pose", {"position": _VECTOR3, "orientation": _QUATERNION})
_COLOR = _obj("foxglove.Color", {"r": _NUM, "g": _NUM, "b": _NUM, "a": _NUM})


def _array(items: dict) -> dict:
    return {"type": "array", "items": items}


_SPHERE = _obj("foxglove.SpherePrimitive", {"pose": _POSE, "size": _VECTOR3, "color": _COLOR})
_CUBE = _obj("foxglove.CubePrimitive", {"pose": _POSE, "size": _VECTOR3, "color": _COLOR})
_CYLINDER = _obj(
    "foxglove.CylinderPrimitive",
    {"pose": _POSE, "size": _VECTOR3, "bottom_scale": _NUM, "top_scale": _NUM, "color": _COLOR},
)
_LINE = _obj(
    "foxglove.LinePrimitive",
    {
        "type": {"title": "foxglove.LineType", "oneOf": [{"title": t, "const": i} for i, t in enumerate(("LINE_STRIP", "LINE_LOOP", "LINE_LIST"))]},
        "pose": _POSE,
        "thickness": _NUM,
        "scale_invariant": _BOOL,
        "points": _array(_POINT3),
        "color": _COLOR,
        "colors": _array(_COLOR),
        "indices": _array({"type": "integer", "minimum": 0}),
    },
)
_TEXT = _obj(
    "foxglove.TextPrimitive",
    {"pose": _POSE, "billboard": _BOOL, "font_size": _NUM, "scale_invariant": _BOOL, "color": _COLOR, "text": _STR},
)
_KEY_VALUE = _obj("foxglove.KeyValuePair", {"key": _STR, "value": _STR})
_ENTITY = _obj(
    "foxglove.SceneEntity",
    {
        "timestamp": _TIME,
        "frame_id": _STR,
        "id": _STR,
        "lifetime": _DURATION,
        "frame_locked": _BOOL,
        "metadata": _array(_KEY_VALUE),
        "arrows": _array({"type": "object"}),
        "cubes": _array(_CUBE),
        "spheres": _array(_SPHERE),
        "cylinders": _array(_CYLINDER),
        "lines": _array(_LINE),
        "triangles": _array({"type": "object"}),
        "texts": _array(_TEXT),
        "models": _array({"type": "object"}),
    },
    required=["timestamp", "frame_id", "id", "lifetime", "frame_locked"],
)
_DELETION = _obj(
    "foxglove.SceneEntityDeletion",
    {"timestamp": _TIME, "type": {"title": "foxglove.SceneEntityDeletionType", "oneOf": [{"title": "MATCHING_ID", "const": 0}, {"title": "ALL", "const": 1}]}, "id": _STR},
)
_FRAME_TRANSFORM = _obj(
    FRAME_TRANSFORM,
    {"timestamp": _TIME, "parent_frame_id": _STR, "child_frame_id": _STR, "translation": _VECTOR3, "rotation": _QUATERNION},
)

SCHEMAS: dict[str, bytes] = {
    SCENE_UPDATE: json.dumps(
        _obj(SCENE_UPDATE, {"deletions": _array(_DELETION), "entities": _array(_ENTITY)})
    ).encode(),
    FRAME_TRANSFORM: json.dumps(_FRAME_TRANSFORM).encode(),
    FRAME_TRANSFORMS: json.dumps(_obj(FRAME_TRANSFORMS, {"transforms": _array(_FRAME_TRANSFORM)})).encode(),
}


def topic_schema(topic: str) -> tuple[str, bytes]:
    """Name and jsonschema of one of hamletd's own topics: a JSON object stamped with t_ns."""
    name = "hamlet." + topic.replace("/", ".")
    schema = {
        "title": name,
        "description": f"hamletd {topic} (SPEC: JSON object with t_ns on the daemon clock)",
        "type": "object",
        "properties": {"t_ns": {"type": "integer", "description": "daemon clock, ns"}},
        "required": ["t_ns"],
    }
    return name, json.dumps(schema).encode()
