"""The ``ros2`` profile: the same channels as standard ROS 2 messages in CDR (``ros2 bag``).

Only messages of the standard packages (sensor_msgs, nav_msgs, geometry_msgs, tf2_msgs,
std_msgs, diagnostic_msgs, visualization_msgs, rcl_interfaces) are used, so ``ros2 bag
play`` can publish every channel on a stock ROS 2 install. Their definitions (Humble;
the same wire format as Iron and Jazzy) are in ``rover_fw/assets/schemas/ros2``.

Where a ROS message has no field for what the rover records, the file still keeps it:

- header stamps are wall clock; the rover clock is ``TimeBase.stamp`` of them (the run
  metadata holds the time base), so no separate field is needed;
- a frame's and a perception's frame number is the MCAP message ``sequence``;
- a command's header stamp is the capture time of the frame it was decided on (zero,
  ROS's "no time", when none: ``source_stamp`` None), its publish time when it was given;
- the odometer (``Pose.distance``) is ``/odometry/distance`` (std_msgs/Float64), written
  just before the odometry message of the same publish time;
- transitions and supervisor events are diagnostic_msgs/DiagnosticArray key-values;
- perception grids are one std_msgs/Float64MultiArray, dims grid x row x col (grids in
  the order navigability, target, familiarity, std; NaN = unscored);
- unevenly spaced LiDAR beams are written as evenly spaced from the first to the last
  (sensor_msgs/LaserScan has no per-beam angle); no return is NaN.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from importlib.resources import files
from typing import Any

import numpy as np
from mcap.records import Schema
from mcap_ros2._dynamic import serialize_dynamic  # the encoder mcap_ros2.writer uses
from mcap_ros2.decoder import DecoderFactory

from hal.perception import Perception
from hal.types import WHEEL_NAMES, ColorOrder, Frame, LaserScan, MotionCommand, Pose, WheelCommand
from rover_fw.config.schema import RoverConfig
from rover_fw.runtime.channels import rover, topics
from rover_fw.runtime.channels.codec import Json, Profile, ReadContext, Topic, unjpeg
from rover_fw.runtime.channels.foxglove import detail_pairs, details_of
from rover_fw.runtime.channels.records import LogEntry, StateTransition
from rover_fw.runtime.channels.scene import (
    Calibration,
    Entity,
    GridMap,
    JpegImage,
    Marker,
    Scene,
    TimeBase,
    Trajectory,
    Transforms,
    quaternion_z,
    scan_arrays,
)
from rover_fw.runtime.failsafes.base import ResumeRule
from rover_fw.runtime.trips import EventKind, SupervisorEvent

MSGDEFS = files("rover_fw") / "assets" / "schemas" / "ros2"
# diagnostic_msgs/DiagnosticStatus levels
OK, WARN, ERROR = 0, 1, 2
EVENT_LEVEL = {EventKind.TRIP: WARN, EventKind.RESET_REFUSED: ERROR}
MARKER_TYPE = {"arrow": 0, "cube": 1, "text": 9}  # visualization_msgs/Marker
_IDENTITY = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}


def msgdef(name: str) -> str:
    """The concatenated ROS 2 message definition of ``name`` (``pkg/msg/Type``)."""
    return (MSGDEFS / f"{name.replace('/msg/', '.')}.msg").read_text()


def stamp(tb: TimeBase, value: float) -> Json:
    sec, nsec = tb.sec_nsec(value)
    return {"sec": sec, "nanosec": nsec}


def header(tb: TimeBase, value: float, frame: str) -> Json:
    return {"stamp": stamp(tb, value), "frame_id": frame}


def header_stamp(tb: TimeBase, h: Any) -> float:
    return tb.stamp(int(h.stamp.sec) * 1_000_000_000 + int(h.stamp.nanosec))


def xyz(x: float, y: float, z: float) -> Json:
    return {"x": float(x), "y": float(y), "z": float(z)}


def xyzw(q: tuple[float, float, float, float]) -> Json:
    return {"x": q[0], "y": q[1], "z": q[2], "w": q[3]}


def yaw_pose(x: float, y: float, z: float, yaw: float) -> Json:
    return {"position": xyz(x, y, z), "orientation": xyzw(quaternion_z(yaw))}


# -- camera --------------------------------------------------------------------------------
def _enc_image(img: JpegImage, tb: TimeBase) -> Json:
    # image_transport's format: "<original encoding>; jpeg compressed <JPEG channel order>"
    original = "bgr8" if img.color_order is ColorOrder.BGR else "rgb8"
    return {
        "header": header(tb, img.stamp, "camera"),
        "format": f"{original}; jpeg compressed bgr8",
        "data": img.jpeg,
    }


def _dec_image(m: Any, ctx: ReadContext) -> Frame:
    if "jpeg" not in m.format:
        raise ValueError(f"camera format {m.format!r} is not jpeg")
    order = ColorOrder.BGR if m.format.startswith("bgr8") else ColorOrder.RGB
    return unjpeg(bytes(m.data), header_stamp(ctx.timebase, m.header), order, ctx.sequence)


def _enc_calibration(c: Calibration, tb: TimeBase) -> Json:
    return {
        "header": header(tb, c.stamp, "camera"),
        "height": c.height,
        "width": c.width,
        "distortion_model": c.distortion_model,
        "d": list(c.d),
        "k": c.k,
        "r": list(c.r),
        "p": c.p,
    }


# -- perception ------------------------------------------------------------------------------
def _enc_perception(p: Perception, _: TimeBase) -> Json:
    grids = np.stack([np.asarray(getattr(p, n), dtype=float) for n in rover.GRIDS])
    cells = p.rows * p.cols
    return {
        "layout": {
            "dim": [
                {"label": ",".join(rover.GRIDS), "size": len(rover.GRIDS), "stride": grids.size},
                {"label": "row", "size": p.rows, "stride": cells},
                {"label": "col", "size": p.cols, "stride": p.cols},
            ],
            "data_offset": 0,
        },
        "data": grids.ravel().tolist(),
    }


def _dec_perception(m: Any, ctx: ReadContext) -> Perception:
    dims = [int(d.size) for d in m.layout.dim]
    if len(dims) != 3 or dims[0] != len(rover.GRIDS):
        raise ValueError(f"perception layout {dims} is not grid x row x col")
    grids = np.array(m.data, dtype=float).reshape(dims)
    return Perception(
        *grids,
        stamp=ctx.timebase.stamp(ctx.publish_ns),
        seq=ctx.sequence,
        source=ctx.perception_source,  # type: ignore[arg-type]
    )


# -- commands --------------------------------------------------------------------------------
def _decided_on(tb: TimeBase, c: MotionCommand | WheelCommand) -> Json:
    """The header of a command: the frame's capture time, or time zero without a frame."""
    if c.source_stamp is None:
        return {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": "base_link"}
    return header(tb, c.source_stamp, "base_link")


def _source_stamp(m: Any, ctx: ReadContext) -> tuple[float, float | None]:
    given = ctx.timebase.stamp(ctx.publish_ns)
    if m.header.stamp.sec == 0 and m.header.stamp.nanosec == 0:
        return given, None
    return given, header_stamp(ctx.timebase, m.header)


def _enc_motion(c: MotionCommand, tb: TimeBase) -> Json:
    return {
        "header": _decided_on(tb, c),
        "twist": {"linear": xyz(c.vx, c.vy, 0.0), "angular": xyz(0.0, 0.0, c.yaw_rate)},
    }


def _dec_motion(m: Any, ctx: ReadContext) -> MotionCommand:
    given, source = _source_stamp(m, ctx)
    t = m.twist
    return MotionCommand(float(t.linear.x), float(t.linear.y), float(t.angular.z), given, source)


def _enc_wheel(c: WheelCommand, tb: TimeBase) -> Json:
    return {
        "header": _decided_on(tb, c),
        "name": list(WHEEL_NAMES),
        "position": [],
        "velocity": [],
        "effort": [float(t) for t in c.throttle],  # throttle in [-1, 1]
    }


def _dec_wheel(m: Any, ctx: ReadContext) -> WheelCommand:
    given, source = _source_stamp(m, ctx)
    by_name = dict(zip(m.name, m.effort, strict=True))
    throttle = tuple(float(by_name[n]) for n in WHEEL_NAMES)
    return WheelCommand(throttle, given, source)  # type: ignore[arg-type]


# -- odometry and frames -----------------------------------------------------------------------
_COVARIANCE_CELLS = (0, 1, 5, 6, 7, 11, 30, 31, 35)  # x, y, yaw of the 6 x 6 pose covariance


def _enc_pose(p: Pose, tb: TimeBase) -> Json:
    covariance = [0.0] * 36
    if len(p.covariance) == len(_COVARIANCE_CELLS):
        for cell, value in zip(_COVARIANCE_CELLS, p.covariance, strict=True):
            covariance[cell] = float(value)
    return {
        "header": header(tb, p.stamp, "odom"),
        "child_frame_id": "base_link",
        "pose": {"pose": yaw_pose(p.x, p.y, 0.0, p.yaw), "covariance": covariance},
        "twist": {
            "twist": {"linear": xyz(p.vx, p.vy, 0.0), "angular": xyz(0.0, 0.0, p.yaw_rate)},
            "covariance": [0.0] * 36,
        },
    }


def _dec_pose(m: Any, ctx: ReadContext) -> Pose:
    pose, twist = m.pose.pose, m.twist.twist
    q = pose.orientation
    covariance = tuple(float(m.pose.covariance[c]) for c in _COVARIANCE_CELLS)
    return Pose(
        x=float(pose.position.x),
        y=float(pose.position.y),
        yaw=math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z)),
        vx=float(twist.linear.x),
        vy=float(twist.linear.y),
        yaw_rate=float(twist.angular.z),
        distance=ctx.distances.pop(ctx.publish_ns, math.nan),
        stamp=header_stamp(ctx.timebase, m.header),
        covariance=covariance if any(covariance) else (),
    )


def _enc_distance(p: Pose, _: TimeBase) -> Json:
    return {"data": float(p.distance)}


def _dec_distance(m: Any, ctx: ReadContext) -> None:
    """Kept for the odometry message of the same publish time, which comes next."""
    ctx.distances = {ctx.publish_ns: float(m.data)}


def _enc_transforms(t: Transforms, tb: TimeBase) -> Json:
    return {
        "transforms": [
            {
                "header": header(tb, t.stamp, tr.parent),
                "child_frame_id": tr.child,
                "transform": {"translation": xyz(*tr.translation), "rotation": xyzw(tr.rotation)},
            }
            for tr in t.transforms
        ]
    }


def _enc_trajectory(t: Trajectory, tb: TimeBase) -> Json:
    return {
        "header": header(tb, t.stamp, "odom"),
        "poses": [
            {"header": header(tb, t.stamp, "odom"), "pose": yaw_pose(x, y, 0.0, yaw)}
            for x, y, yaw in t.points
        ],
    }


# -- lidar ---------------------------------------------------------------------------------------
def _scan_encoder(config: RoverConfig) -> Callable[[LaserScan, TimeBase], Json]:
    lidar = config.lidar

    def encode(s: LaserScan, tb: TimeBase) -> Json:
        angles, ranges = scan_arrays(s)
        step = (angles[-1] - angles[0]) / (angles.size - 1) if angles.size > 1 else 0.0
        return {
            "header": header(tb, s.stamp, "lidar"),
            "angle_min": float(angles[0]),
            "angle_max": float(angles[-1]),
            "angle_increment": float(step),
            "time_increment": 0.0,
            "scan_time": 0.0,
            "range_min": float(lidar.min_range_m),
            "range_max": float(lidar.max_range_m),
            "ranges": np.where(np.isfinite(ranges), ranges, math.nan).tolist(),
            "intensities": [] if s.intensities is None else np.asarray(s.intensities).tolist(),
        }

    return encode


def _dec_scan(m: Any, ctx: ReadContext) -> LaserScan:
    ranges = np.array(m.ranges, dtype=float)
    angles = np.linspace(float(m.angle_min), float(m.angle_max), ranges.size)
    intensities = np.array(m.intensities, dtype=float) if len(m.intensities) else None
    return LaserScan(angles, ranges, header_stamp(ctx.timebase, m.header), intensities)


# -- map and scene -------------------------------------------------------------------------------
def _enc_grid(g: GridMap, tb: TimeBase) -> Json:
    rows, cols = g.layer.occupied.shape
    return {
        "header": header(tb, g.stamp, "map"),
        "info": {
            "map_load_time": stamp(tb, g.stamp),
            "resolution": float(g.layer.resolution),
            "width": int(cols),
            "height": int(rows),
            "origin": {"position": xyz(*g.layer.origin, 0.0), "orientation": _IDENTITY},
        },
        "data": g.occupancy().astype(np.int8).ravel().tolist(),
    }


def _marker(m: Marker, entity: Entity, index: int, tb: TimeBase, t: float) -> Json:
    r, g, b, a = m.color
    length, width, height = m.size
    scale = xyz(length, width, height) if m.kind != "text" else xyz(0.0, 0.0, length)
    return {
        "header": header(tb, t, entity.frame),
        "ns": entity.id,
        "id": index,
        "type": MARKER_TYPE[m.kind],
        "action": 0,
        "pose": yaw_pose(*m.position, m.yaw),
        "scale": scale,
        "color": {"r": r, "g": g, "b": b, "a": a},
        "lifetime": {"sec": 0, "nanosec": 0},
        "frame_locked": True,
        "text": m.text,
    }


def _enc_scene(s: Scene, tb: TimeBase) -> Json:
    return {
        "markers": [
            _marker(m, e, i, tb, s.stamp) for e in s.entities for i, m in enumerate(e.markers)
        ]
    }


# -- state, supervisor, log ---------------------------------------------------------------------
def _enc_transition(t: StateTransition, tb: TimeBase) -> Json:
    values = [("source", t.source), ("trigger", t.trigger), ("reason", t.reason)]
    return {
        "header": header(tb, t.stamp, ""),
        "status": [
            {
                "level": OK,
                "name": "mission/state",
                "message": t.dest,
                "hardware_id": "",
                "values": [{"key": k, "value": v} for k, v in values],
            }
        ],
    }


def _key_values(status: Any) -> dict[str, str]:
    return {str(kv.key): str(kv.value) for kv in status.values}


def _dec_transition(m: Any, ctx: ReadContext) -> StateTransition:
    status = m.status[0]
    values = _key_values(status)
    return StateTransition(
        header_stamp(ctx.timebase, m.header),
        values["source"],
        str(status.message),
        values["trigger"],
        values["reason"],
    )


def _enc_event(e: SupervisorEvent, tb: TimeBase) -> Json:
    values = [{"key": "kind", "value": str(e.kind)}, {"key": "rule", "value": str(e.rule)}]
    details = [{"key": f"details.{p['key']}", "value": p["value"]} for p in detail_pairs(e.details)]
    return {
        "header": header(tb, e.time, ""),
        "status": [
            {
                "level": EVENT_LEVEL.get(e.kind, OK),
                "name": e.check,
                "message": e.reason,
                "hardware_id": "supervisor",
                "values": values + details,
            }
        ],
    }


def _dec_event(m: Any, ctx: ReadContext) -> SupervisorEvent:
    status = m.status[0]
    values = _key_values(status)
    details = [
        {"key": k.removeprefix("details."), "value": v}
        for k, v in values.items()
        if k.startswith("details.")
    ]
    return SupervisorEvent(
        header_stamp(ctx.timebase, m.header),
        str(status.name),
        EventKind(values["kind"]),
        str(status.message),
        ResumeRule(values["rule"]),
        details_of(details),
    )


def _enc_log(e: LogEntry, tb: TimeBase) -> Json:
    return {
        "stamp": stamp(tb, e.stamp),
        "level": int(min(max(e.level, 10), 50)),  # rcl_interfaces/Log levels are logging's
        "name": e.name,
        "msg": e.message,
        "file": e.file,
        "function": "",
        "line": int(e.line),
    }


def _dec_log(m: Any, ctx: ReadContext) -> LogEntry:
    t = ctx.timebase.stamp(int(m.stamp.sec) * 1_000_000_000 + int(m.stamp.nanosec))
    return LogEntry(t, int(m.level), str(m.name), str(m.msg), str(m.file), int(m.line))


def _topic(
    topic: str,
    name: str,
    encode: Callable[[Any, TimeBase], Json],
    decode: Callable[[Any, ReadContext], Any] | None = None,
    kind: type | None = None,
) -> Topic:
    return Topic(topic, name, msgdef(name).encode(), encode, decode, kind)


def _serializer(topic: Topic) -> Callable[[Any], bytes]:
    encoders = serialize_dynamic(topic.schema_name, topic.schema.decode())
    return encoders[topic.schema_name]


def _deserializer(topic: Topic) -> Callable[[bytes], Any]:
    decoder = DecoderFactory().decoder_for(
        "cdr", Schema(id=0, name=topic.schema_name, encoding="ros2msg", data=topic.schema)
    )
    if decoder is None:
        raise ValueError(f"no CDR decoder for {topic.schema_name}")
    return decoder


def profile(config: RoverConfig) -> Profile:
    """The profile; the LiDAR's configured range limits go into every scan."""
    items = (
        _topic(topics.CAMERA, "sensor_msgs/msg/CompressedImage", _enc_image, _dec_image, Frame),
        _topic(topics.CALIBRATION, "sensor_msgs/msg/CameraInfo", _enc_calibration),
        _topic(
            topics.PERCEPTION,
            "std_msgs/msg/Float64MultiArray",
            _enc_perception,
            _dec_perception,
            Perception,
        ),
        _topic(
            topics.STATE,
            "diagnostic_msgs/msg/DiagnosticArray",
            _enc_transition,
            _dec_transition,
            StateTransition,
        ),
        _topic(
            topics.MOTION, "geometry_msgs/msg/TwistStamped", _enc_motion, _dec_motion, MotionCommand
        ),
        _topic(topics.WHEEL, "sensor_msgs/msg/JointState", _enc_wheel, _dec_wheel, WheelCommand),
        _topic(
            topics.ODOMETRY_DISTANCE, "std_msgs/msg/Float64", _enc_distance, _dec_distance, Pose
        ),
        _topic(topics.ODOMETRY, "nav_msgs/msg/Odometry", _enc_pose, _dec_pose, Pose),
        _topic(topics.TF, "tf2_msgs/msg/TFMessage", _enc_transforms),
        _topic(topics.TRAJECTORY, "nav_msgs/msg/Path", _enc_trajectory),
        _topic(
            topics.LIDAR, "sensor_msgs/msg/LaserScan", _scan_encoder(config), _dec_scan, LaserScan
        ),
        _topic(topics.MAP, "nav_msgs/msg/OccupancyGrid", _enc_grid),
        _topic(topics.SCENE, "visualization_msgs/msg/MarkerArray", _enc_scene),
        _topic(
            topics.EVENTS,
            "diagnostic_msgs/msg/DiagnosticArray",
            _enc_event,
            _dec_event,
            SupervisorEvent,
        ),
        _topic(topics.LOG, "rcl_interfaces/msg/Log", _enc_log, _dec_log, LogEntry),
    )
    return Profile(
        name="ros2",
        mcap_profile="ros2",
        schema_encoding="ros2msg",
        message_encoding="cdr",
        topics={t.topic: t for t in items},
        serializer=_serializer,
        deserializer=_deserializer,
    )
