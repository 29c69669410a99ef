"""Judging a foxglove-profile recording as Foxglove does: official schemas and parser rules.

- :func:`parser_problems`: the rules of Foxglove's JSON-schema channel parser (the one
  Foxglove and Lichtblick run on a ``jsonschema`` channel; a schema it rejects drops the
  whole channel with "Error in topic"): every object lists its ``properties``, every field
  has one ``type`` of boolean, string, number, integer, object or array, arrays hold
  scalars or objects (no arrays of arrays), strings are plain or base64, ``oneOf`` only
  for numeric constants.
- :func:`message_problems`: what a message must not hold: null anywhere, nested arrays.
- :func:`check_recording`: every message of every channel against its channel's schema,
  the official Foxglove schema of that name (bundled, NOTICE.md) and both rule sets.
- :func:`mission_items`: a short made-up mission, every recorded type in firmware order.
"""

from __future__ import annotations

import json
import math
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
from jsonschema import Draft202012Validator
from mcap.reader import make_reader

from hal.perception import Perception
from hal.types import ColorOrder, Frame, LaserScan, MotionCommand, Pose, WheelCommand
from rover_fw.runtime.channels import GridMap, LogEntry, MapAlignment, StateTransition
from rover_fw.runtime.failsafes import ResumeRule
from rover_fw.runtime.report import MapLayer
from rover_fw.runtime.trips import EventKind, SupervisorEvent
from statemachine.look_around import Candidate, LookAroundResult

OFFICIAL = Path(__file__).resolve().parents[2] / "rover_fw/assets/schemas/foxglove"
SCALARS = {"boolean", "string", "number", "integer"}


def parser_problems(schema: dict[str, Any], path: str = "") -> list[str]:
    """Why Foxglove's JSON-schema parser would reject ``schema`` (an object schema)."""
    if schema.get("type") != "object":
        return [f"{path or '/'}: type {schema.get('type')!r} is not 'object'"]
    if not isinstance(schema.get("properties"), dict):
        return [f"{path or '/'}: an object without properties"]
    problems: list[str] = []
    for name, field in schema["properties"].items():
        where = f"{path}.{name}"
        if "oneOf" in field:
            if not all(isinstance(alt.get("const"), int | float) for alt in field["oneOf"]):
                problems.append(f"{where}: oneOf alternatives must be numeric constants")
            continue
        kind = field.get("type")
        if kind == "object":
            problems += parser_problems(field, where)
        elif kind == "array":
            items = field.get("items", {})
            if items.get("type") == "object":
                problems += parser_problems(items, where + "[]")
            elif not _scalar(items.get("type")):
                problems.append(f"{where}[]: unsupported item type {items.get('type')!r}")
            elif items.get("contentEncoding") is not None:
                problems.append(f"{where}[]: contentEncoding on array items")
        elif not _scalar(kind):
            problems.append(f"{where}: unsupported type {kind!r}")
        elif kind == "string" and field.get("contentEncoding") not in (None, "base64"):
            problems.append(f"{where}: contentEncoding {field['contentEncoding']!r}")
    return problems


def _scalar(kind: object) -> bool:
    """One scalar type; a list of types (``["number", "null"]``) is what the parser rejects."""
    return isinstance(kind, str) and kind in SCALARS


def message_problems(value: Any, path: str = "") -> list[str]:
    """Nulls and nested arrays in a decoded JSON message."""
    if value is None:
        return [f"{path or '/'}: null"]
    if isinstance(value, dict):
        return [p for k, v in value.items() for p in message_problems(v, f"{path}.{k}")]
    if isinstance(value, list):
        problems = [
            f"{path}[{i}]: nested array" for i, v in enumerate(value) if isinstance(v, list)
        ]
        return problems + [
            p for i, v in enumerate(value) for p in message_problems(v, f"{path}[{i}]")
        ]
    return []


def official(name: str) -> dict[str, Any]:
    return json.loads((OFFICIAL / f"{name}.json").read_text())


def check_recording(path: Path) -> Counter[str]:
    """Messages per topic, after asserting every one of them passes every check."""
    counts: Counter[str] = Counter()
    validators: dict[int, list[Draft202012Validator]] = {}
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            assert schema is not None and schema.encoding == "jsonschema", channel.topic
            assert channel.message_encoding == "json", channel.topic
            if schema.id not in validators:
                declared = json.loads(schema.data)
                assert parser_problems(declared) == [], (channel.topic, parser_problems(declared))
                checks = [Draft202012Validator(declared)]
                if schema.name.startswith("foxglove."):
                    checks.append(Draft202012Validator(official(schema.name)))
                validators[schema.id] = checks
            body = json.loads(message.data, parse_constant=_not_json)
            assert message_problems(body) == [], (channel.topic, message_problems(body)[:5])
            for validator in validators[schema.id]:
                errors = [e.message for e in validator.iter_errors(body)]
                assert errors == [], (channel.topic, schema.name, errors[:3])
            counts[channel.topic] += 1
    return counts


def _not_json(token: str) -> None:
    raise AssertionError(f"{token} is not JSON")


def mission_items(ticks: int = 30) -> list[object]:
    """A short mission's worth of every recorded type, in the order the firmware makes them."""
    walls = np.zeros((40, 60), bool)
    walls[0, :] = walls[-1, :] = walls[:, 0] = walls[:, -1] = True
    items: list[object] = [
        GridMap(100.0, MapLayer(walls, 0.05, (-1.5, -1.0), target_xy=(1.0, 0.5))),
        StateTransition(100.0, "idle", "look_around", "start", "mission started"),
    ]
    y, x = np.mgrid[0:48, 0:64]
    bins = np.linspace(0, 2 * math.pi, 36, endpoint=False)
    for i in range(ticks):
        t = 100.0 + 0.1 * i
        pose = Pose(0.02 * i, 0.01 * i, 0.05 * i, 0.2, 0.0, 0.5, 0.022 * i, t, (0.01,) * 9)
        items += [MapAlignment(t, 0.5, -0.2, 0.1), pose]
        angles = np.linspace(-math.pi, math.pi, 120, endpoint=False) + 0.002 * (i % 2)
        ranges = 1.0 + 0.5 * np.abs(np.sin(angles))
        ranges[::17] = np.nan
        items.append(LaserScan(angles, ranges, t, intensities=np.full(120, 30.0)))
        image = np.clip(np.stack([x * 3 + i, y * 4, (x + y) % 255], -1), 0, 255).astype(np.uint8)
        items.append(Frame(image, t, ColorOrder.RGB, seq=i))
        grid = np.array([[0.1 * (i % 5), -0.2, 0.3], [0.5, 0.0, 0.9]])
        items.append(Perception(grid, -grid, np.abs(grid), grid * 10 + 20, t, seq=i))
        items.append(MotionCommand(0.2, 0.0, 0.1, t + 0.05, source_stamp=t))
        items.append(WheelCommand((0.1, 0.12, 0.1, 0.12), t + 0.06, source_stamp=t))
        if i == 10:
            items.append(
                LookAroundResult(
                    100.0,
                    t,
                    0.0,
                    None,
                    bins,
                    np.cos(bins),
                    np.cos(bins),
                    np.cos(bins),
                    np.zeros(36),
                    np.full(36, -0.5),
                    (Candidate(0.3, 0.9, False, -0.5), Candidate(-2.0, 0.4, True, 0.6)),
                    6.2,
                    10,
                    True,
                )
            )
            items.append(StateTransition(t, "look_around", "navigate", "chosen", "C0"))
        if i == 20:
            details = {"nearest_m": 0.21, "sector": "front"}
            items.append(
                SupervisorEvent(
                    t, "lidar_proximity", EventKind.TRIP, "0.21 m", ResumeRule.AUTO, details
                )
            )
            items.append(LogEntry(t, 30, "rover_fw.runtime.supervisor", "hold: lidar", "s.py", 3))
    items.append(WheelCommand((0.0, 0.0, 0.0, 0.0), 100.0 + 0.1 * ticks))  # a hold: no source
    return items
