"""JSON Schemas of the rover's own channels (no Foxglove well-known schema fits them).

Plain numbers and arrays, so Foxglove's Raw Messages, Plot and State Transitions
panels show them as they are (e.g. plot ``/perception.navigability[0][1]``).
"""

from __future__ import annotations

from rover_fw.runtime.channels.foxglove import JsonSchema, number_array, time_schema

_STAMP = {"type": "number", "description": "seconds on the rover clock"}
_OPT_STAMP = {"type": ["number", "null"], "description": "capture time of the source frame"}
_GRID = {"type": "array", "items": number_array("one tile row")}


def _object(title: str, description: str, properties: dict[str, object]) -> JsonSchema:
    return {
        "title": title,
        "description": description,
        "type": "object",
        "properties": {"timestamp": time_schema("Time of the record"), **properties},
    }


PERCEPTION = _object(
    "rover_fw.Perception",
    "Per-tile score grids of one frame (row 0 near, col 0 left)",
    {
        "stamp": _STAMP,
        "seq": {"type": "integer"},
        "source": {"type": "string", "description": "clip or oracle (simulation only)"},
        "navigability": _GRID,
        "target": _GRID,
        "familiarity": _GRID,
        "std": _GRID,
    },
)

MOTION_COMMAND = _object(
    "rover_fw.MotionCommand",
    "Body-frame velocity decided by the decision layer",
    {
        "vx": {"type": "number"},
        "vy": {"type": "number"},
        "yaw_rate": {"type": "number"},
        "stamp": _STAMP,
        "source_stamp": _OPT_STAMP,
    },
)

WHEEL_COMMAND = _object(
    "rover_fw.WheelCommand",
    "Per-wheel throttle actually sent to the ESCs (FL, FR, RL, RR)",
    {
        "throttle": number_array("throttle in [-1, 1] per wheel"),
        "wheels": {"type": "array", "items": {"type": "string"}},
        "stamp": _STAMP,
        "source_stamp": _OPT_STAMP,
    },
)

STATE_TRANSITION = _object(
    "rover_fw.StateTransition",
    "A mission state machine transition",
    {
        "stamp": _STAMP,
        "source": {"type": "string"},
        "dest": {"type": "string"},
        "trigger": {"type": "string"},
        "reason": {"type": "string"},
    },
)

SUPERVISOR_EVENT = _object(
    "rover_fw.SupervisorEvent",
    "A safety supervisor trip, resume or reset",
    {
        "time": _STAMP,
        "check": {"type": "string"},
        "kind": {"type": "string", "enum": ["trip", "resume", "reset", "reset_refused"]},
        "reason": {"type": "string"},
        "rule": {"type": "string", "enum": ["auto", "latched"]},
        "details": {"type": "object"},
    },
)
