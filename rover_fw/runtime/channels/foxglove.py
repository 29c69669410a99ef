"""Foxglove well-known message schemas as JSON Schema, so Foxglove's panels recognise them.

Written from the field tables of the Foxglove schema reference
(https://docs.foxglove.dev/docs/visualization/message-schemas/): with JSON message
encoding, Foxglove matches the schema *name* (``foxglove.CompressedImage`` etc.), a
``time`` is ``{"sec", "nsec"}`` and ``bytes`` are base64 strings. Fields we add for
an exact round trip (``seq``, ``yaw``...) are extra properties the panels ignore.
"""

from __future__ import annotations

from typing import Any

JsonSchema = dict[str, Any]


def time_schema(description: str) -> JsonSchema:
    return {
        "type": "object",
        "title": "time",
        "description": description,
        "properties": {
            "sec": {"type": "integer", "minimum": 0},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999},
        },
    }


def _xyz(title: str, description: str, names: tuple[str, ...]) -> JsonSchema:
    return {
        "title": title,
        "description": description,
        "type": "object",
        "properties": {n: {"type": "number", "description": f"{n} component"} for n in names},
    }


def pose_schema(description: str) -> JsonSchema:
    return {
        "title": "foxglove.Pose",
        "description": description,
        "type": "object",
        "properties": {
            "position": _xyz("foxglove.Vector3", "Position in metres", ("x", "y", "z")),
            "orientation": _xyz(
                "foxglove.Quaternion", "Orientation as a unit quaternion", ("x", "y", "z", "w")
            ),
        },
    }


def number_array(description: str) -> JsonSchema:
    return {"type": "array", "items": {"type": ["number", "null"]}, "description": description}


COMPRESSED_IMAGE: JsonSchema = {
    "title": "foxglove.CompressedImage",
    "description": "A compressed image",
    "type": "object",
    "properties": {
        "timestamp": time_schema("Capture time of the image"),
        "frame_id": {"type": "string", "description": "Frame of reference of the image"},
        "data": {
            "type": "string",
            "contentEncoding": "base64",
            "description": "Compressed image data",
        },
        "format": {"type": "string", "description": "Image format: jpeg, png or webp"},
    },
}

LASER_SCAN: JsonSchema = {
    "title": "foxglove.LaserScan",
    "description": "One scan of a planar laser range-finder",
    "type": "object",
    "properties": {
        "timestamp": time_schema("Time of the scan"),
        "frame_id": {"type": "string", "description": "Frame of reference"},
        "pose": pose_schema("Origin of the scan relative to its frame"),
        "start_angle": {"type": "number", "description": "Bearing of the first point, rad"},
        "end_angle": {"type": "number", "description": "Bearing of the last point, rad"},
        "ranges": number_array(
            "Distances at equally spaced angles from start_angle to end_angle; null = no return"
        ),
        "intensities": number_array("Intensity of each detection"),
    },
}

POSE_IN_FRAME: JsonSchema = {
    "title": "foxglove.PoseInFrame",
    "description": "A timestamped pose in a named frame",
    "type": "object",
    "properties": {
        "timestamp": time_schema("Time of the pose"),
        "frame_id": {"type": "string", "description": "Frame of the pose"},
        "pose": pose_schema("Pose in the frame"),
    },
}

FRAME_TRANSFORM: JsonSchema = {
    "title": "foxglove.FrameTransform",
    "description": "Transform from a parent frame to a child frame",
    "type": "object",
    "properties": {
        "timestamp": time_schema("Time of the transform"),
        "parent_frame_id": {"type": "string", "description": "Name of the parent frame"},
        "child_frame_id": {"type": "string", "description": "Name of the child frame"},
        "translation": _xyz("foxglove.Vector3", "Child origin in the parent", ("x", "y", "z")),
        "rotation": _xyz(
            "foxglove.Quaternion", "Child orientation in the parent", ("x", "y", "z", "w")
        ),
    },
}
