"""JSON Schemas of the rover's own channels and of the fields it adds to Foxglove's.

Written to the rules of Foxglove's JSON-schema channel parser, so every panel can use
them: each field has exactly one type (no ``["number", "null"]``), arrays are flat
(no arrays of arrays), every object lists its properties, and no message holds a null.
A value that may be missing is left out of the message instead.
"""

from __future__ import annotations

from typing import Any

JsonSchema = dict[str, Any]

STAMP: JsonSchema = {"type": "number", "description": "rover clock, s (simulated time in sim)"}
TIME: JsonSchema = {
    "type": "object",
    "title": "time",
    "description": "wall-clock time of the record",
    "properties": {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999},
    },
}


def numbers(description: str) -> JsonSchema:
    return {"type": "array", "items": {"type": "number"}, "description": description}


def integers(description: str) -> JsonSchema:
    return {"type": "array", "items": {"type": "integer"}, "description": description}


def strings(description: str) -> JsonSchema:
    return {"type": "array", "items": {"type": "string"}, "description": description}


def text(description: str) -> JsonSchema:
    return {"type": "string", "description": description}


def number(description: str) -> JsonSchema:
    return {"type": "number", "description": description}


def record(title: str, description: str, properties: dict[str, JsonSchema]) -> JsonSchema:
    return {
        "title": title,
        "description": description,
        "type": "object",
        "properties": {"timestamp": TIME, "stamp": STAMP, **properties},
    }


GRIDS = ("navigability", "target", "familiarity", "std")
_TILE = "tile scores, row-major: index = row * cols + col (row 0 near, col 0 left)"

PERCEPTION = record(
    "rover_fw.Perception",
    "Per-tile scores of one frame",
    {
        "seq": {"type": "integer", "description": "camera frame number"},
        "source": text("clip or oracle (simulation only)"),
        "rows": {"type": "integer"},
        "cols": {"type": "integer"},
        **{name: numbers(_TILE) for name in GRIDS},
        "unscored": {
            "type": "object",
            "description": "per grid, the indices of tiles without a score (0 above)",
            "properties": {name: integers("tile indices") for name in GRIDS},
        },
    },
)

_SOURCE_STAMP = number("capture time of the frame decided on (absent: no frame)")

MOTION_COMMAND = record(
    "rover_fw.MotionCommand",
    "Body-frame velocity decided by the mission",
    {
        "vx": number("m/s forward"),
        "vy": number("m/s left"),
        "yaw_rate": number("rad/s counter-clockwise"),
        "source_stamp": _SOURCE_STAMP,
    },
)

WHEEL_COMMAND = record(
    "rover_fw.WheelCommand",
    "Per-wheel throttle actually sent to the ESCs",
    {
        "throttle": numbers("throttle in [-1, 1], in the order of wheels"),
        "wheels": strings("front_left, front_right, rear_left, rear_right"),
        "source_stamp": _SOURCE_STAMP,
    },
)

STATE_TRANSITION = record(
    "rover_fw.StateTransition",
    "A mission state machine transition",
    {
        "source": text("state left"),
        "dest": text("state entered"),
        "trigger": text("what fired the transition"),
        "reason": text("why"),
    },
)

KEY_VALUE: JsonSchema = {
    "type": "object",
    "properties": {"key": text("name"), "value": text("JSON text of the value")},
}

SUPERVISOR_EVENT = record(
    "rover_fw.SupervisorEvent",
    "A safety supervisor trip, resume or reset",
    {
        "check": text("the check that tripped or cleared"),
        "kind": {"type": "string", "enum": ["trip", "resume", "reset", "reset_refused"]},
        "reason": text("why"),
        "rule": {"type": "string", "enum": ["auto", "latched"]},
        "details": {"type": "array", "items": KEY_VALUE, "description": "the finding's details"},
    },
)

#: fields the rover adds to Foxglove messages, so its records read back exactly
FRAME_EXTRAS: dict[str, JsonSchema] = {
    "stamp": STAMP,
    "seq": {"type": "integer", "description": "camera frame number"},
    "color_order": text("rgb or bgr: the camera's channel order"),
}
POSE_EXTRAS: dict[str, JsonSchema] = {
    "stamp": STAMP,
    "yaw": number("rad"),
    "vx": number("m/s forward"),
    "vy": number("m/s left"),
    "yaw_rate": number("rad/s"),
    "distance": number("odometer, m"),
    "covariance": numbers("x, y, yaw covariance, 3 x 3 row-major"),
}
SCAN_EXTRAS: dict[str, JsonSchema] = {
    "stamp": STAMP,
    "angles": numbers("the true bearing of each beam, when they are not evenly spaced"),
}
STAMP_EXTRA: dict[str, JsonSchema] = {"stamp": STAMP}
