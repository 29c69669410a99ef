"""What both recording profiles draw, worked out once: times, frames, transforms, markers.

The profiles (:mod:`.foxglove`, :mod:`.ros2`) only spell these values in their own
message types, so the two files always show the same scene.

Frames (REP 105): ``map`` (the simulation's map; on the rover, where odometry
started) -> ``odom`` (odometry's origin) -> ``base_link`` (the rover) -> ``camera``
(optical convention: z forward, x right, y down, as camera models expect) and
``lidar`` (the scanner, turned by its mount yaw).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from hal.types import ColorOrder, LaserScan, Pose
from rover_fw.config.schema import RoverConfig
from rover_fw.runtime.report import MapLayer
from statemachine.look_around import LookAroundResult

MAP, ODOM, BASE, CAMERA_FRAME, LIDAR_FRAME = "map", "odom", "base_link", "camera", "lidar"

#: trajectory points: a new one once the rover moved or turned this much since the last
TRAJECTORY_STEP_M = 0.05
TRAJECTORY_STEP_RAD = 0.1
TRAJECTORY_SEND_PERIOD_S = 1.0  # the whole trajectory is sent at most this often
TRAJECTORY_MAX_POINTS = 4000  # then every other point goes, so the shape stays


@dataclass(frozen=True)
class TimeBase:
    """Rover clock seconds <-> wall-clock nanoseconds: the clock's start is the wall time then.

    Log and header times are wall clock, so viewers show the date of the mission; the
    rover clock (simulated time in ``rover-fw sim``) stays in each message's ``stamp``.
    """

    clock_origin_s: float
    wall_origin_ns: int

    def ns(self, stamp: float) -> int:
        return self.wall_origin_ns + round((float(stamp) - self.clock_origin_s) * 1e9)

    def stamp(self, ns: int) -> float:
        return round(self.clock_origin_s + (int(ns) - self.wall_origin_ns) / 1e9, 9)

    def sec_nsec(self, stamp: float) -> tuple[int, int]:
        sec, nsec = divmod(self.ns(stamp), 1_000_000_000)
        if sec < 0:
            raise ValueError(f"stamp {stamp!r} lies before 1970 on the wall clock")
        return sec, nsec


@dataclass(frozen=True)
class Transform:
    parent: str
    child: str
    translation: tuple[float, float, float]
    rotation: tuple[float, float, float, float]  # x, y, z, w


@dataclass(frozen=True)
class Transforms:
    stamp: float
    transforms: tuple[Transform, ...]


@dataclass(frozen=True)
class JpegImage:
    jpeg: bytes
    stamp: float
    seq: int
    color_order: ColorOrder
    width: int
    height: int


@dataclass(frozen=True)
class Calibration:
    """A pinhole camera without distortion, from the configured horizontal field of view."""

    stamp: float
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    distortion_model = "plumb_bob"
    d = (0.0, 0.0, 0.0, 0.0, 0.0)  # no distortion
    r = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)  # a monocular camera: no rectification

    @property
    def k(self) -> list[float]:
        return [self.fx, 0.0, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0]

    @property
    def p(self) -> list[float]:
        return [self.fx, 0.0, self.cx, 0.0, 0.0, self.fy, self.cy, 0.0, 0.0, 0.0, 1.0, 0.0]


@dataclass(frozen=True)
class Trajectory:
    stamp: float
    points: tuple[tuple[float, float, float], ...]  # x, y, yaw in odom


@dataclass(frozen=True)
class GridMap:
    stamp: float
    layer: MapLayer

    def occupancy(self) -> np.ndarray:
        """0 free, 100 occupied (ROS OccupancyGrid values), row 0 = lowest y."""
        return np.where(self.layer.occupied, 100, 0).astype(np.uint8)


@dataclass(frozen=True)
class Marker:
    """One primitive of a scene entity; ``kind`` is arrow, cube or text."""

    kind: str
    position: tuple[float, float, float]
    yaw: float
    size: tuple[float, float, float]
    color: tuple[float, float, float, float]
    text: str = ""


@dataclass(frozen=True)
class Entity:
    id: str
    frame: str
    markers: tuple[Marker, ...]


@dataclass(frozen=True)
class Scene:
    """Every entity known so far; sent whole, so the latest message says it all."""

    stamp: float
    entities: tuple[Entity, ...]


def scan_arrays(scan: LaserScan) -> tuple[np.ndarray, np.ndarray]:
    """A scan's angles and ranges, flat; raises on angles a viewer cannot place."""
    angles = np.asarray(scan.angles, dtype=float).ravel()
    if angles.size == 0 or not np.all(np.isfinite(angles)):
        raise ValueError("scan angles are empty or non-finite")
    return angles, np.asarray(scan.ranges, dtype=float).ravel()


def quaternion_z(yaw: float) -> tuple[float, float, float, float]:
    return (0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0))


def _multiply(
    a: tuple[float, float, float, float], b: tuple[float, float, float, float]
) -> tuple[float, float, float, float]:
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    )


def camera_rotation(pitch_down_rad: float) -> tuple[float, float, float, float]:
    """base_link -> optical camera frame, the camera tilted down by ``pitch_down_rad``."""
    pitch = (0.0, math.sin(pitch_down_rad / 2.0), 0.0, math.cos(pitch_down_rad / 2.0))
    optical = (-0.5, 0.5, -0.5, 0.5)  # x right, y down, z forward
    return _multiply(pitch, optical)


def map_alignment(truth: tuple[float, float, float], pose: Pose) -> tuple[float, float, float]:
    """The odom frame's pose in the map, so that ``pose`` lands on ``truth`` (x, y, yaw)."""
    yaw = truth[2] - pose.yaw
    c, s = math.cos(yaw), math.sin(yaw)
    return truth[0] - (c * pose.x - s * pose.y), truth[1] - (s * pose.x + c * pose.y), yaw


@dataclass
class SceneState:
    """What the derived channels need to remember between records (writer thread only)."""

    config: RoverConfig
    target_label: str = ""
    alignment: tuple[float, float, float] = (0.0, 0.0, 0.0)
    pose: Pose | None = None
    entities: dict[str, Entity] = field(default_factory=dict)
    _points: list[tuple[float, float, float]] = field(default_factory=list)
    _last_sent: float = -math.inf

    def transforms(self, pose: Pose) -> Transforms:
        """map -> odom -> base_link and the two sensor frames, all at the pose's time."""
        g = self.config.geometry
        mx, my, myaw = self.alignment
        mount = math.radians(self.config.lidar.mount_yaw_deg)
        return Transforms(
            pose.stamp,
            (
                Transform(MAP, ODOM, (mx, my, 0.0), quaternion_z(myaw)),
                Transform(ODOM, BASE, (pose.x, pose.y, 0.0), quaternion_z(pose.yaw)),
                Transform(
                    BASE,
                    CAMERA_FRAME,
                    (0.0, 0.0, g.camera_height_m),
                    camera_rotation(math.radians(g.camera_pitch_deg)),
                ),
                Transform(BASE, LIDAR_FRAME, (0.0, 0.0, 0.0), quaternion_z(mount)),
            ),
        )

    def calibration(self, image: JpegImage) -> Calibration:
        fx = (image.width / 2.0) / math.tan(math.radians(self.config.geometry.camera_hfov_deg) / 2)
        return Calibration(
            image.stamp, image.width, image.height, fx, fx, image.width / 2.0, image.height / 2.0
        )

    def trajectory(self, pose: Pose) -> Trajectory | None:
        """Add ``pose`` to the path; the whole path when it is due (at most once a second)."""
        self.pose = pose
        point = (pose.x, pose.y, pose.yaw)
        if not all(math.isfinite(v) for v in point):
            return None
        if not self._points or _moved(self._points[-1], point):
            self._points.append(point)
            if len(self._points) > TRAJECTORY_MAX_POINTS:
                self._points = self._points[::2]
        if pose.stamp - self._last_sent < TRAJECTORY_SEND_PERIOD_S:
            return None
        self._last_sent = pose.stamp
        tail = () if self._points[-1] == point else (point,)
        return Trajectory(pose.stamp, (*self._points, *tail))

    def with_map(self, grid: GridMap) -> Scene | None:
        """The target entity, where the map knows it (simulation)."""
        if grid.layer.target_xy is None:
            return None
        x, y = grid.layer.target_xy
        label = self.target_label or "target"
        self.entities["target"] = Entity(
            "target",
            MAP,
            (
                Marker("cube", (x, y, 0.15), 0.0, (0.3, 0.3, 0.3), (0.55, 0.35, 0.2, 0.9)),
                Marker("text", (x, y, 0.5), 0.0, (0.2, 0.2, 0.2), (1.0, 1.0, 1.0, 1.0), label),
            ),
        )
        return Scene(grid.stamp, tuple(self.entities.values()))

    def with_look_around(self, result: LookAroundResult) -> Scene | None:
        """The ranked candidates C0, C1... as arrows from where the rover turned."""
        if self.pose is None:
            return None
        x, y = self.pose.x, self.pose.y
        markers: list[Marker] = []
        for i, c in enumerate(result.candidates):
            colour = (0.2, 0.8, 0.2, 1.0) if i == 0 else (0.6, 0.6, 0.6, 0.8)
            if c.target:
                colour = (0.7, 0.3, 0.8, 1.0)
            length = 1.0 if i == 0 else 0.6
            tip = (x + 1.1 * length * math.cos(c.heading), y + 1.1 * length * math.sin(c.heading))
            markers += [
                Marker("arrow", (x, y, 0.1), c.heading, (length, 0.05, 0.1), colour),
                Marker("text", (*tip, 0.2), 0.0, (0.15, 0.15, 0.15), colour, f"C{i}"),
            ]
        self.entities["look_around"] = Entity("look_around", ODOM, tuple(markers))
        return Scene(result.finished, tuple(self.entities.values()))


def _moved(a: Sequence[float], b: Sequence[float]) -> bool:
    turn = abs(math.remainder(b[2] - a[2], math.tau))
    return math.hypot(b[0] - a[0], b[1] - a[1]) >= TRAJECTORY_STEP_M or turn >= TRAJECTORY_STEP_RAD
