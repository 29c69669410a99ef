"""The ``foxglove`` profile: JSON messages, each Foxglove channel with its official schema.

The schemas of Foxglove's message types come from ``rover_fw/assets/schemas/foxglove``
(copied from the ``@foxglove/schemas`` npm package, NOTICE.md there). A channel's
schema is the official one plus the fields the rover adds so its records read back
exactly (``stamp`` on the rover clock, a frame's ``seq``...): extra properties that
the official schemas allow and the panels ignore. Every message follows the rules of
:mod:`rover_fw.runtime.channels.rover`: no nulls, no nested arrays.

Times: ``timestamp`` is wall clock (:class:`TimeBase`); ``stamp`` the rover clock.
A LiDAR beam without a return has range 0 (Foxglove draws every range it gets and
JSON has no NaN; no real return is that short), read back as NaN.
"""

from __future__ import annotations

import base64
import json
import math
from collections.abc import Callable, Iterable
from functools import cache
from importlib.resources import files
from typing import Any

import numpy as np

from hal.perception import Perception
from hal.types import WHEEL_NAMES, ColorOrder, Frame, LaserScan, MotionCommand, Pose, WheelCommand
from rover_fw.runtime.channels import rover, topics
from rover_fw.runtime.channels.codec import Json, Profile, ReadContext, Topic, unjpeg
from rover_fw.runtime.channels.records import LogEntry, StateTransition
from rover_fw.runtime.channels.scene import (
    Calibration,
    GridMap,
    JpegImage,
    Marker,
    Scene,
    TimeBase,
    Trajectory,
    Transforms,
    scan_arrays,
)
from rover_fw.runtime.failsafes.base import ResumeRule
from rover_fw.runtime.trips import EventKind, SupervisorEvent

SCHEMAS = files("rover_fw") / "assets" / "schemas" / "foxglove"
UINT8 = 1  # foxglove.NumericType
LOG_LEVELS = {10: 1, 20: 2, 30: 3, 40: 4, 50: 5}  # logging -> foxglove.LogLevel


@cache
def official_schema(name: str) -> Json:
    """The bundled official JSON Schema of ``name`` (e.g. ``foxglove.LaserScan``)."""
    return json.loads((SCHEMAS / f"{name}.json").read_text())


def with_extras(name: str, extras: dict[str, Json]) -> Json:
    """The official schema with the rover's extra properties added."""
    schema = json.loads(json.dumps(official_schema(name)))
    schema["properties"].update(extras)
    return schema


def finite(value: float, what: str) -> float:
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{what} is {value}: JSON messages hold finite numbers only")
    return value


def finite_list(values: Iterable[float], what: str) -> list[float]:
    return [finite(v, what) for v in np.asarray(list(values), dtype=float).ravel()]


def time(tb: TimeBase, stamp: float) -> Json:
    sec, nsec = tb.sec_nsec(stamp)
    return {"sec": sec, "nsec": nsec}


def vector(values: Iterable[float], names: str = "xyz") -> Json:
    return {n: finite(v, n) for n, v in zip(names, values, strict=True)}


def pose(x: float, y: float, z: float, rotation: Iterable[float]) -> Json:
    return {"position": vector((x, y, z)), "orientation": vector(rotation, "xyzw")}


def yaw_pose(x: float, y: float, z: float, yaw: float) -> Json:
    return pose(x, y, z, (0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0)))


# -- camera --------------------------------------------------------------------------------
def _enc_image(img: JpegImage, tb: TimeBase) -> Json:
    return {
        "timestamp": time(tb, img.stamp),
        "frame_id": "camera",
        "data": base64.b64encode(img.jpeg).decode("ascii"),
        "format": "jpeg",
        "stamp": img.stamp,
        "seq": img.seq,
        "color_order": str(img.color_order),
    }


def _dec_image(m: Json, _: ReadContext) -> Frame:
    if m.get("format") != "jpeg":
        raise ValueError(f"camera format {m.get('format')!r} is not jpeg")
    data = base64.b64decode(m["data"], validate=True)
    order = ColorOrder(m.get("color_order", "rgb"))
    return unjpeg(data, float(m["stamp"]), order, int(m.get("seq", 0)))


def _enc_calibration(c: Calibration, tb: TimeBase) -> Json:
    return {
        "timestamp": time(tb, c.stamp),
        "frame_id": "camera",
        "width": c.width,
        "height": c.height,
        "distortion_model": c.distortion_model,
        "D": list(c.d),
        "K": c.k,
        "R": list(c.r),
        "P": c.p,
    }


# -- perception ------------------------------------------------------------------------------
def _enc_perception(p: Perception, tb: TimeBase) -> Json:
    message: Json = {
        "timestamp": time(tb, p.stamp),
        "stamp": p.stamp,
        "seq": p.seq,
        "source": p.source,
        "rows": p.rows,
        "cols": p.cols,
        "unscored": {},
    }
    for name in rover.GRIDS:
        flat = np.asarray(getattr(p, name), dtype=float).ravel()
        missing = ~np.isfinite(flat)
        message[name] = np.where(missing, 0.0, flat).tolist()
        message["unscored"][name] = np.flatnonzero(missing).tolist()
    return message


def _dec_perception(m: Json, _: ReadContext) -> Perception:
    rows, cols = int(m["rows"]), int(m["cols"])
    grids = {}
    for name in rover.GRIDS:
        grid = np.array(m[name], dtype=float)
        grid[np.asarray(m["unscored"].get(name, []), dtype=int)] = math.nan
        grids[name] = grid.reshape(rows, cols)
    return Perception(
        **grids, stamp=float(m["stamp"]), seq=int(m["seq"]), source=str(m.get("source", "clip"))
    )


# -- commands --------------------------------------------------------------------------------
def _with_source(message: Json, source_stamp: float | None) -> Json:
    if source_stamp is not None:
        message["source_stamp"] = finite(source_stamp, "source_stamp")
    return message


def _enc_motion(c: MotionCommand, tb: TimeBase) -> Json:
    message = {
        "timestamp": time(tb, c.stamp),
        "stamp": c.stamp,
        "vx": finite(c.vx, "vx"),
        "vy": finite(c.vy, "vy"),
        "yaw_rate": finite(c.yaw_rate, "yaw_rate"),
    }
    return _with_source(message, c.source_stamp)


def _dec_motion(m: Json, _: ReadContext) -> MotionCommand:
    src = m.get("source_stamp")
    return MotionCommand(
        float(m["vx"]),
        float(m["vy"]),
        float(m["yaw_rate"]),
        float(m["stamp"]),
        None if src is None else float(src),
    )


def _enc_wheel(c: WheelCommand, tb: TimeBase) -> Json:
    message = {
        "timestamp": time(tb, c.stamp),
        "stamp": c.stamp,
        "throttle": finite_list(c.throttle, "throttle"),
        "wheels": list(WHEEL_NAMES),
    }
    return _with_source(message, c.source_stamp)


def _dec_wheel(m: Json, _: ReadContext) -> WheelCommand:
    src = m.get("source_stamp")
    throttle = tuple(float(t) for t in m["throttle"])
    return WheelCommand(throttle, float(m["stamp"]), None if src is None else float(src))  # type: ignore[arg-type]


# -- odometry and frames -----------------------------------------------------------------------
def _enc_pose(p: Pose, tb: TimeBase) -> Json:
    return {
        "timestamp": time(tb, p.stamp),
        "frame_id": "odom",
        "pose": yaw_pose(p.x, p.y, 0.0, p.yaw),
        "stamp": p.stamp,
        "yaw": finite(p.yaw, "yaw"),
        "vx": finite(p.vx, "vx"),
        "vy": finite(p.vy, "vy"),
        "yaw_rate": finite(p.yaw_rate, "yaw_rate"),
        "distance": finite(p.distance, "distance"),
        "covariance": finite_list(p.covariance, "covariance"),
    }


def _dec_pose(m: Json, _: ReadContext) -> Pose:
    pos = m["pose"]["position"]
    return Pose(
        x=float(pos["x"]),
        y=float(pos["y"]),
        yaw=float(m["yaw"]),
        vx=float(m["vx"]),
        vy=float(m["vy"]),
        yaw_rate=float(m["yaw_rate"]),
        distance=float(m["distance"]),
        stamp=float(m["stamp"]),
        covariance=tuple(float(v) for v in m.get("covariance", [])),
    )


def _enc_transforms(t: Transforms, tb: TimeBase) -> Json:
    return {
        "transforms": [
            {
                "timestamp": time(tb, t.stamp),
                "parent_frame_id": tr.parent,
                "child_frame_id": tr.child,
                "translation": vector(tr.translation),
                "rotation": vector(tr.rotation, "xyzw"),
            }
            for tr in t.transforms
        ]
    }


def _enc_trajectory(t: Trajectory, tb: TimeBase) -> Json:
    return {
        "timestamp": time(tb, t.stamp),
        "frame_id": "odom",
        "poses": [yaw_pose(x, y, 0.0, yaw) for x, y, yaw in t.points],
    }


# -- lidar ---------------------------------------------------------------------------------------
def _enc_scan(s: LaserScan, tb: TimeBase) -> Json:
    angles, ranges = scan_arrays(s)
    intensities = np.asarray([] if s.intensities is None else s.intensities, dtype=float).ravel()
    message: Json = {
        "timestamp": time(tb, s.stamp),
        "frame_id": "lidar",
        "pose": pose(0.0, 0.0, 0.0, (0.0, 0.0, 0.0, 1.0)),
        "start_angle": float(angles[0]),
        "end_angle": float(angles[-1]),
        "ranges": np.where(np.isfinite(ranges) & (ranges > 0), ranges, 0.0).tolist(),
        "intensities": np.where(np.isfinite(intensities), intensities, 0.0).tolist(),
        "stamp": s.stamp,
    }
    steps = np.diff(angles)
    if steps.size and not np.allclose(steps, steps[0], rtol=1e-6, atol=1e-9):
        message["angles"] = angles.tolist()  # Foxglove assumes even spacing; keep the truth
    return message


def _dec_scan(m: Json, _: ReadContext) -> LaserScan:
    ranges = np.array(m["ranges"], dtype=float)
    ranges[~(ranges > 0)] = math.nan
    if "angles" in m:
        angles = np.array(m["angles"], dtype=float)
    else:
        angles = np.linspace(float(m["start_angle"]), float(m["end_angle"]), ranges.size)
    raw = m.get("intensities") or []
    intensities = np.array(raw, dtype=float) if raw else None
    return LaserScan(angles, ranges, float(m["stamp"]), intensities)


# -- map and scene -------------------------------------------------------------------------------
def _enc_grid(g: GridMap, tb: TimeBase) -> Json:
    cols = g.layer.occupied.shape[1]
    return {
        "timestamp": time(tb, g.stamp),
        "frame_id": "map",
        "pose": pose(g.layer.origin[0], g.layer.origin[1], 0.0, (0.0, 0.0, 0.0, 1.0)),
        "column_count": int(cols),
        "cell_size": {"x": float(g.layer.resolution), "y": float(g.layer.resolution)},
        "row_stride": int(cols),
        "cell_stride": 1,
        "fields": [{"name": "occupancy", "offset": 0, "type": UINT8}],
        "data": base64.b64encode(g.occupancy().tobytes()).decode("ascii"),
    }


def _colour(m: Marker) -> Json:
    return vector(m.color, "rgba")


def _arrow(m: Marker) -> Json:
    length, diameter, head = m.size
    return {
        "pose": yaw_pose(*m.position, m.yaw),
        "shaft_length": length * 0.75,
        "shaft_diameter": diameter,
        "head_length": length * 0.25,
        "head_diameter": head,
        "color": _colour(m),
    }


def _cube(m: Marker) -> Json:
    return {"pose": yaw_pose(*m.position, m.yaw), "size": vector(m.size), "color": _colour(m)}


def _text(m: Marker) -> Json:
    return {
        "pose": yaw_pose(*m.position, 0.0),
        "billboard": True,
        "font_size": m.size[0],
        "scale_invariant": False,
        "color": _colour(m),
        "text": m.text,
    }


_PRIMITIVES: dict[str, tuple[str, Callable[[Marker], Json]]] = {
    "arrow": ("arrows", _arrow),
    "cube": ("cubes", _cube),
    "text": ("texts", _text),
}
_LISTS = ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts", "models")


def _enc_scene(s: Scene, tb: TimeBase) -> Json:
    entities = []
    for e in s.entities:
        entity: Json = {
            "timestamp": time(tb, s.stamp),
            "frame_id": e.frame,
            "id": e.id,
            "lifetime": {"sec": 0, "nsec": 0},
            "frame_locked": True,
            "metadata": [],
            **{name: [] for name in _LISTS},
        }
        for m in e.markers:
            name, build = _PRIMITIVES[m.kind]
            entity[name].append(build(m))
        entities.append(entity)
    return {"deletions": [], "entities": entities}


# -- state, supervisor, log ---------------------------------------------------------------------
def _enc_transition(t: StateTransition, tb: TimeBase) -> Json:
    return {
        "timestamp": time(tb, t.stamp),
        "stamp": t.stamp,
        "source": t.source,
        "dest": t.dest,
        "trigger": t.trigger,
        "reason": t.reason,
    }


def _dec_transition(m: Json, _: ReadContext) -> StateTransition:
    return StateTransition(
        float(m["stamp"]), str(m["source"]), str(m["dest"]), str(m["trigger"]), str(m["reason"])
    )


def _enc_event(e: SupervisorEvent, tb: TimeBase) -> Json:
    return {
        "timestamp": time(tb, e.time),
        "stamp": e.time,
        "check": e.check,
        "kind": str(e.kind),
        "reason": e.reason,
        "rule": str(e.rule),
        "details": detail_pairs(e.details),
    }


def detail_pairs(details: Any) -> list[Json]:
    """Event details as key / JSON-text pairs (any value, no object without properties)."""
    return [{"key": str(k), "value": json.dumps(plain(v))} for k, v in dict(details).items()]


def details_of(pairs: Iterable[Json]) -> dict[str, Any]:
    return {str(p["key"]): json.loads(p["value"]) for p in pairs}


def _dec_event(m: Json, _: ReadContext) -> SupervisorEvent:
    return SupervisorEvent(
        float(m["stamp"]),
        str(m["check"]),
        EventKind(m["kind"]),
        str(m["reason"]),
        ResumeRule(m["rule"]),
        details_of(m.get("details", [])),
    )


def plain(value: Any) -> Any:
    """A JSON-safe copy of event details: numpy to Python, non-finite to None."""
    if isinstance(value, dict):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple | np.ndarray):
        return [plain(v) for v in value]
    if isinstance(value, bool | np.bool_):
        return bool(value)
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        return float(value) if math.isfinite(value) else None
    if value is None or isinstance(value, str):
        return value
    return str(value)


def _enc_log(e: LogEntry, tb: TimeBase) -> Json:
    return {
        "timestamp": time(tb, e.stamp),
        "level": LOG_LEVELS.get(10 * min(max(e.level // 10, 1), 5), 0),
        "message": e.message,
        "name": e.name,
        "file": e.file,
        "line": int(e.line),
        "stamp": e.stamp,
    }


def _dec_log(m: Json, _: ReadContext) -> LogEntry:
    level = {v: k for k, v in LOG_LEVELS.items()}.get(int(m["level"]), 0)
    return LogEntry(
        float(m["stamp"]), level, str(m["name"]), str(m["message"]), str(m["file"]), int(m["line"])
    )


def _topic(
    topic: str,
    schema: Json,
    encode: Callable[[Any, TimeBase], Json],
    decode: Callable[[Json, ReadContext], Any] | None = None,
    kind: type | None = None,
) -> Topic:
    text = json.dumps(schema, separators=(",", ":")).encode()
    return Topic(topic, schema["title"], text, encode, decode, kind)


def _dumps(_: Topic) -> Callable[[Any], bytes]:
    return lambda message: json.dumps(message, allow_nan=False, separators=(",", ":")).encode()


def _loads(_: Topic) -> Callable[[bytes], Any]:
    return json.loads


TOPICS = (
    _topic(
        topics.CAMERA,
        with_extras("foxglove.CompressedImage", rover.FRAME_EXTRAS),
        _enc_image,
        _dec_image,
        Frame,
    ),
    _topic(topics.CALIBRATION, official_schema("foxglove.CameraCalibration"), _enc_calibration),
    _topic(topics.PERCEPTION, rover.PERCEPTION, _enc_perception, _dec_perception, Perception),
    _topic(topics.STATE, rover.STATE_TRANSITION, _enc_transition, _dec_transition, StateTransition),
    _topic(topics.MOTION, rover.MOTION_COMMAND, _enc_motion, _dec_motion, MotionCommand),
    _topic(topics.WHEEL, rover.WHEEL_COMMAND, _enc_wheel, _dec_wheel, WheelCommand),
    _topic(
        topics.ODOMETRY,
        with_extras("foxglove.PoseInFrame", rover.POSE_EXTRAS),
        _enc_pose,
        _dec_pose,
        Pose,
    ),
    _topic(topics.TF, official_schema("foxglove.FrameTransforms"), _enc_transforms),
    _topic(topics.TRAJECTORY, official_schema("foxglove.PosesInFrame"), _enc_trajectory),
    _topic(
        topics.LIDAR,
        with_extras("foxglove.LaserScan", rover.SCAN_EXTRAS),
        _enc_scan,
        _dec_scan,
        LaserScan,
    ),
    _topic(topics.MAP, official_schema("foxglove.Grid"), _enc_grid),
    _topic(topics.SCENE, official_schema("foxglove.SceneUpdate"), _enc_scene),
    _topic(topics.EVENTS, rover.SUPERVISOR_EVENT, _enc_event, _dec_event, SupervisorEvent),
    _topic(
        topics.LOG, with_extras("foxglove.Log", rover.STAMP_EXTRA), _enc_log, _dec_log, LogEntry
    ),
)

PROFILE = Profile(
    name="foxglove",
    mcap_profile="",
    schema_encoding="jsonschema",
    message_encoding="json",
    topics={t.topic: t for t in TOPICS},
    serializer=_dumps,
    deserializer=_loads,
)
