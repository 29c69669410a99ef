"""The ros2 profile read by an independent reader (rosbags), with ROS 2's own type definitions."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore
from support import ManualClock
from support.recordings import mission_items

from hal.types import LaserScan, MotionCommand, Pose
from rover_fw.config.schema import Recorder as RecorderSettings
from rover_fw.config.schema import RoverConfig
from rover_fw.runtime.channels import ros2
from rover_fw.runtime.recorder import Recorder

SETTINGS = RecorderSettings(
    profile="ros2",
    flush_interval_s=0.05,
    fsync=False,
    chunk_size_bytes=4096,
    max_pending_frames=1000,
)
TYPES = {
    "/camera": "sensor_msgs/msg/CompressedImage",
    "/camera/calibration": "sensor_msgs/msg/CameraInfo",
    "/perception": "std_msgs/msg/Float64MultiArray",
    "/state": "diagnostic_msgs/msg/DiagnosticArray",
    "/command/motion": "geometry_msgs/msg/TwistStamped",
    "/command/wheel": "sensor_msgs/msg/JointState",
    "/odometry/distance": "std_msgs/msg/Float64",
    "/odometry": "nav_msgs/msg/Odometry",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/trajectory": "nav_msgs/msg/Path",
    "/lidar": "sensor_msgs/msg/LaserScan",
    "/map": "nav_msgs/msg/OccupancyGrid",
    "/scene": "visualization_msgs/msg/MarkerArray",
    "/supervisor/events": "diagnostic_msgs/msg/DiagnosticArray",
    "/log": "rcl_interfaces/msg/Log",
}


@pytest.fixture(scope="module")
def bag(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[object]]:
    items = mission_items()
    path = tmp_path_factory.mktemp("ros2") / "mission.mcap"
    rec = Recorder(path, SETTINGS, ManualClock(100.0, step=0.001), config=RoverConfig())
    for item in items:
        assert rec.record(item)
    rec.close()
    assert rec.health.snapshot() == {} and rec.stats().dropped == {}
    return path, items


def _messages(path: Path, store: Stores) -> dict[str, list[object]]:
    typestore = get_typestore(store)
    out: dict[str, list[object]] = {}
    with Reader(path) as reader:
        for connection in reader.connections:
            assert connection.msgtype == TYPES[connection.topic]
        for connection, _, raw in reader.messages():
            out.setdefault(connection.topic, []).append(
                typestore.deserialize_cdr(raw, connection.msgtype)
            )
    return out


@pytest.mark.parametrize("store", [Stores.ROS2_HUMBLE, Stores.ROS2_JAZZY])
def test_rosbags_reads_every_channel_with_the_standard_types(
    bag: tuple[Path, list[object]], store: Stores
) -> None:
    path, items = bag
    messages = _messages(path, store)
    assert set(messages) == set(TYPES)
    assert len(messages["/camera"]) == len(messages["/lidar"]) == len(messages["/odometry"]) == 30

    poses = [i for i in items if isinstance(i, Pose)]
    for pose, odom, distance in zip(
        poses, messages["/odometry"], messages["/odometry/distance"], strict=True
    ):
        assert (odom.pose.pose.position.x, odom.pose.pose.position.y) == (pose.x, pose.y)
        assert odom.twist.twist.angular.z == pose.yaw_rate
        assert 2 * math.atan2(odom.pose.pose.orientation.z, odom.pose.pose.orientation.w) == (
            pytest.approx(pose.yaw)
        )
        assert distance.data == pose.distance
        assert (odom.header.frame_id, odom.child_frame_id) == ("odom", "base_link")

    scans = [i for i in items if isinstance(i, LaserScan)]
    for scan, msg in zip(scans, messages["/lidar"], strict=True):
        np.testing.assert_allclose(msg.ranges, scan.ranges, rtol=1e-6, equal_nan=True)
        assert msg.header.frame_id == "lidar" and msg.range_max == RoverConfig().lidar.max_range_m

    image = messages["/camera"][0]
    assert image.format == "rgb8; jpeg compressed bgr8" and image.header.frame_id == "camera"
    assert cv2.imdecode(np.asarray(image.data), cv2.IMREAD_COLOR).shape == (48, 64, 3)
    info = messages["/camera/calibration"][0]
    assert (info.width, info.height, info.k[2], info.k[5]) == (64, 48, 32.0, 24.0)

    tf = messages["/tf"][0].transforms
    assert [(t.header.frame_id, t.child_frame_id) for t in tf] == [
        ("map", "odom"),
        ("odom", "base_link"),
        ("base_link", "camera"),
        ("base_link", "lidar"),
    ]
    grid = messages["/map"][0]
    assert (grid.info.width, grid.info.height) == (60, 40)
    assert grid.info.resolution == pytest.approx(0.05)  # float32
    assert set(np.asarray(grid.data).tolist()) == {0, 100}
    scene = messages["/scene"][-1].markers
    assert {m.ns for m in scene} == {"target", "look_around"}
    assert [m.text for m in scene if m.type == 9] == ["target", "C0", "C1"]

    motion = next(i for i in items if isinstance(i, MotionCommand))
    twist = messages["/command/motion"][0]
    assert (twist.twist.linear.x, twist.twist.angular.z) == (motion.vx, motion.yaw_rate)
    wheel = messages["/command/wheel"][0]
    assert list(wheel.name) == ["front_left", "front_right", "rear_left", "rear_right"]
    assert list(wheel.effort) == [0.1, 0.12, 0.1, 0.12]
    grids = messages["/perception"][0]
    assert [d.size for d in grids.layout.dim] == [4, 2, 3] and len(grids.data) == 24
    states = [m.status[0].message for m in messages["/state"]]
    assert states == ["look_around", "navigate"]
    (event,) = messages["/supervisor/events"]
    assert (event.status[0].name, event.status[0].level) == ("lidar_proximity", 1)
    assert {kv.key: kv.value for kv in event.status[0].values}["details.sector"] == '"front"'
    (log,) = messages["/log"]
    assert (log.level, log.msg) == (30, "hold: lidar")


def test_the_bundled_definitions_are_the_standard_ones() -> None:
    typestore = get_typestore(Stores.ROS2_HUMBLE)
    for name in set(TYPES.values()):
        assert ros2.msgdef(name) == typestore.generate_msgdef(name, ros_version=2)[0], name


def test_header_times_are_wall_clock_and_the_profile_says_ros2(
    bag: tuple[Path, list[object]],
) -> None:
    path, _ = bag
    with Reader(path) as reader:
        assert reader.start_time > 1_700_000_000 * 10**9  # not 1970
        assert reader.message_count > 250
