"""JSON encoding of every recorded type, and back: one :class:`ChannelCodec` per topic.

Strict JSON (``allow_nan=False``): a non-finite number is written as ``null`` and
read back as ``nan``, which is what a LiDAR "no return" or an unscored tile is.
Times are ``{"sec", "nsec"}`` for Foxglove plus an exact float ``stamp``.
"""

from __future__ import annotations

import base64
import json
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from hal.perception import Perception
from hal.types import WHEEL_NAMES, ColorOrder, Frame, LaserScan, MotionCommand, Pose, WheelCommand
from rover_fw.runtime.channels import foxglove, rover
from rover_fw.runtime.channels.records import StateTransition
from rover_fw.runtime.failsafes.base import ResumeRule
from rover_fw.runtime.trips import EventKind, SupervisorEvent

Json = dict[str, Any]


@dataclass(frozen=True)
class EncodeOptions:
    jpeg_quality: int = 80
    lidar_mount_yaw_rad: float = 0.0


@dataclass(frozen=True)
class ChannelCodec:
    topic: str
    schema_name: str
    schema: Json
    kind: type
    encode: Callable[[Any, EncodeOptions], Json]
    decode: Callable[[Json], Any]


# -- helpers -----------------------------------------------------------------------
def to_time(stamp: float) -> Json:
    ns = round(float(stamp) * 1e9)
    if ns < 0:
        raise ValueError(f"stamp {stamp!r} is negative; Foxglove times start at 0")
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def num(x: float) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def opt_num(x: float | None) -> float | None:
    return None if x is None else num(x)


def unnum(x: float | None) -> float:
    return math.nan if x is None else float(x)


def num_list(a: np.ndarray) -> list[float | None]:
    flat = np.asarray(a, dtype=float).ravel()
    return [float(v) if math.isfinite(v) else None for v in flat]


def grid(a: np.ndarray) -> list[list[float | None]]:
    arr = np.asarray(a, dtype=float)
    return [num_list(row) for row in arr]


def ungrid(rows: list[list[float | None]]) -> np.ndarray:
    return np.array([[unnum(v) for v in row] for row in rows], dtype=float).reshape(len(rows), -1)


def quaternion_z(yaw: float) -> Json:
    return {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2.0), "w": math.cos(yaw / 2.0)}


def plain(value: Any) -> Any:
    """A JSON-safe copy of event details: numpy to Python, non-finite to null."""
    if isinstance(value, Mapping):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple | np.ndarray):
        return [plain(v) for v in value]
    if isinstance(value, bool | np.bool_):
        return bool(value)
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        return num(value)
    if value is None or isinstance(value, str):
        return value
    return str(value)


def dumps(message: Json) -> bytes:
    return json.dumps(message, allow_nan=False, separators=(",", ":")).encode()


# -- camera ------------------------------------------------------------------------
def _enc_frame(frame: Frame, opt: EncodeOptions) -> Json:
    bgr = frame.image if frame.color_order is ColorOrder.BGR else frame.image[:, :, ::-1]
    ok, jpeg = cv2.imencode(
        ".jpg", np.ascontiguousarray(bgr), [cv2.IMWRITE_JPEG_QUALITY, opt.jpeg_quality]
    )
    if not ok:
        raise ValueError(f"JPEG encoding failed for a {frame.width}x{frame.height} frame")
    return {
        "timestamp": to_time(frame.stamp),
        "frame_id": "camera",
        "data": base64.b64encode(jpeg.tobytes()).decode("ascii"),
        "format": "jpeg",
        "stamp": frame.stamp,
        "seq": frame.seq,
        "color_order": str(frame.color_order),
    }


def _dec_frame(m: Json) -> Frame:
    if m.get("format") != "jpeg":
        raise ValueError(f"camera format {m.get('format')!r} is not jpeg")
    raw = np.frombuffer(base64.b64decode(m["data"], validate=True), dtype=np.uint8)
    bgr = cv2.imdecode(raw, cv2.IMREAD_COLOR)
    if bgr is None:
        raise ValueError("camera frame is not a decodable JPEG")
    order = ColorOrder(m.get("color_order", "rgb"))
    image = bgr if order is ColorOrder.BGR else np.ascontiguousarray(bgr[:, :, ::-1])
    return Frame(image, float(m["stamp"]), order, int(m.get("seq", 0)))


# -- perception --------------------------------------------------------------------
def _enc_perception(p: Perception, _: EncodeOptions) -> Json:
    return {
        "timestamp": to_time(p.stamp),
        "stamp": p.stamp,
        "seq": p.seq,
        "source": p.source,
        "navigability": grid(p.navigability),
        "target": grid(p.target),
        "familiarity": grid(p.familiarity),
        "std": grid(p.std),
    }


def _dec_perception(m: Json) -> Perception:
    source = m["source"]
    if source not in ("clip", "oracle"):
        raise ValueError(f"perception source {source!r} is not clip or oracle")
    return Perception(
        navigability=ungrid(m["navigability"]),
        target=ungrid(m["target"]),
        familiarity=ungrid(m["familiarity"]),
        std=ungrid(m["std"]),
        stamp=float(m["stamp"]),
        seq=int(m["seq"]),
        source=source,
    )


# -- commands ----------------------------------------------------------------------
def _enc_motion(c: MotionCommand, _: EncodeOptions) -> Json:
    return {
        "timestamp": to_time(c.stamp),
        "vx": num(c.vx),
        "vy": num(c.vy),
        "yaw_rate": num(c.yaw_rate),
        "stamp": c.stamp,
        "source_stamp": opt_num(c.source_stamp),
    }


def _dec_motion(m: Json) -> MotionCommand:
    src = m.get("source_stamp")
    return MotionCommand(
        unnum(m["vx"]),
        unnum(m["vy"]),
        unnum(m["yaw_rate"]),
        float(m["stamp"]),
        None if src is None else float(src),
    )


def _enc_wheel(c: WheelCommand, _: EncodeOptions) -> Json:
    return {
        "timestamp": to_time(c.stamp),
        "throttle": [float(t) for t in c.throttle],
        "wheels": list(WHEEL_NAMES),
        "stamp": c.stamp,
        "source_stamp": opt_num(c.source_stamp),
    }


def _dec_wheel(m: Json) -> WheelCommand:
    src = m.get("source_stamp")
    throttle = tuple(float(t) for t in m["throttle"])
    return WheelCommand(throttle, float(m["stamp"]), None if src is None else float(src))  # type: ignore[arg-type]


# -- odometry ----------------------------------------------------------------------
def _enc_pose(p: Pose, _: EncodeOptions) -> Json:
    return {
        "timestamp": to_time(p.stamp),
        "frame_id": "odom",
        "pose": {
            "position": {"x": num(p.x), "y": num(p.y), "z": 0.0},
            "orientation": quaternion_z(p.yaw),
        },
        "stamp": p.stamp,
        "yaw": num(p.yaw),
        "vx": num(p.vx),
        "vy": num(p.vy),
        "yaw_rate": num(p.yaw_rate),
        "distance": num(p.distance),
        "covariance": num_list(np.asarray(p.covariance, dtype=float)),
    }


def _dec_pose(m: Json) -> Pose:
    pos = m["pose"]["position"]
    return Pose(
        x=unnum(pos["x"]),
        y=unnum(pos["y"]),
        yaw=unnum(m["yaw"]),
        vx=unnum(m["vx"]),
        vy=unnum(m["vy"]),
        yaw_rate=unnum(m["yaw_rate"]),
        distance=unnum(m["distance"]),
        stamp=float(m["stamp"]),
        covariance=tuple(unnum(v) for v in m.get("covariance", [])),
    )


def _enc_transform(p: Pose, _: EncodeOptions) -> Json:
    """odom -> base_link, so Foxglove's 3D panel moves the scans with the rover."""
    return {
        "timestamp": to_time(p.stamp),
        "parent_frame_id": "odom",
        "child_frame_id": "base_link",
        "translation": {"x": num(p.x), "y": num(p.y), "z": 0.0},
        "rotation": quaternion_z(p.yaw),
    }


# -- lidar -------------------------------------------------------------------------
def _enc_scan(s: LaserScan, opt: EncodeOptions) -> Json:
    angles = np.asarray(s.angles, dtype=float).ravel()
    if angles.size == 0 or not np.all(np.isfinite(angles)):
        raise ValueError("scan angles are empty or non-finite")
    message: Json = {
        "timestamp": to_time(s.stamp),
        "frame_id": "base_link",
        "pose": {
            "position": {"x": 0.0, "y": 0.0, "z": 0.0},
            "orientation": quaternion_z(opt.lidar_mount_yaw_rad),
        },
        "start_angle": float(angles[0]),
        "end_angle": float(angles[-1]),
        "ranges": num_list(s.ranges),
        "intensities": [] if s.intensities is None else num_list(s.intensities),
        "stamp": s.stamp,
    }
    steps = np.diff(angles)
    if steps.size and not np.allclose(steps, steps[0], rtol=1e-6, atol=1e-9):
        message["angles"] = angles.tolist()  # Foxglove assumes even spacing; keep the truth
    return message


def _dec_scan(m: Json) -> LaserScan:
    ranges = np.array([unnum(v) for v in m["ranges"]], dtype=float)
    if "angles" in m:
        angles = np.array(m["angles"], dtype=float)
    else:
        angles = np.linspace(float(m["start_angle"]), float(m["end_angle"]), ranges.size)
    raw = m.get("intensities") or []
    intensities = np.array([unnum(v) for v in raw], dtype=float) if raw else None
    return LaserScan(angles, ranges, float(m["stamp"]), intensities)


# -- state and supervisor -------------------------------------------------------------
def _enc_transition(t: StateTransition, _: EncodeOptions) -> Json:
    return {
        "timestamp": to_time(t.stamp),
        "stamp": t.stamp,
        "source": t.source,
        "dest": t.dest,
        "trigger": t.trigger,
        "reason": t.reason,
    }


def _dec_transition(m: Json) -> StateTransition:
    return StateTransition(
        float(m["stamp"]), str(m["source"]), str(m["dest"]), str(m["trigger"]), str(m["reason"])
    )


def _enc_event(e: SupervisorEvent, _: EncodeOptions) -> Json:
    return {
        "timestamp": to_time(e.time),
        "time": e.time,
        "check": e.check,
        "kind": str(e.kind),
        "reason": e.reason,
        "rule": str(e.rule),
        "details": plain(e.details),
    }


def _dec_event(m: Json) -> SupervisorEvent:
    details = m.get("details") or {}
    if not isinstance(details, dict):
        raise ValueError("supervisor event details are not an object")
    return SupervisorEvent(
        float(m["time"]),
        str(m["check"]),
        EventKind(m["kind"]),
        str(m["reason"]),
        ResumeRule(m["rule"]),
        details,
    )


CAMERA = "/camera"
PERCEPTION = "/perception"
STATE = "/state"
MOTION = "/command/motion"
WHEEL = "/command/wheel"
ODOMETRY = "/odometry"
TF = "/tf"
LIDAR = "/lidar"
EVENTS = "/supervisor/events"

CODECS: tuple[ChannelCodec, ...] = (
    ChannelCodec(
        CAMERA, "foxglove.CompressedImage", foxglove.COMPRESSED_IMAGE, Frame, _enc_frame, _dec_frame
    ),
    ChannelCodec(
        PERCEPTION,
        "rover_fw.Perception",
        rover.PERCEPTION,
        Perception,
        _enc_perception,
        _dec_perception,
    ),
    ChannelCodec(
        STATE,
        "rover_fw.StateTransition",
        rover.STATE_TRANSITION,
        StateTransition,
        _enc_transition,
        _dec_transition,
    ),
    ChannelCodec(
        MOTION,
        "rover_fw.MotionCommand",
        rover.MOTION_COMMAND,
        MotionCommand,
        _enc_motion,
        _dec_motion,
    ),
    ChannelCodec(
        WHEEL, "rover_fw.WheelCommand", rover.WHEEL_COMMAND, WheelCommand, _enc_wheel, _dec_wheel
    ),
    ChannelCodec(
        ODOMETRY, "foxglove.PoseInFrame", foxglove.POSE_IN_FRAME, Pose, _enc_pose, _dec_pose
    ),
    ChannelCodec(LIDAR, "foxglove.LaserScan", foxglove.LASER_SCAN, LaserScan, _enc_scan, _dec_scan),
    ChannelCodec(
        EVENTS,
        "rover_fw.SupervisorEvent",
        rover.SUPERVISOR_EVENT,
        SupervisorEvent,
        _enc_event,
        _dec_event,
    ),
)

#: Derived channels: written for Foxglove, not read back (the pose carries the same data).
DERIVED: tuple[tuple[str, str, Json, Callable[[Any, EncodeOptions], Json], type], ...] = (
    (TF, "foxglove.FrameTransform", foxglove.FRAME_TRANSFORM, _enc_transform, Pose),
)

BY_TOPIC: dict[str, ChannelCodec] = {c.topic: c for c in CODECS}
BY_TYPE: dict[type, ChannelCodec] = {c.kind: c for c in CODECS}
