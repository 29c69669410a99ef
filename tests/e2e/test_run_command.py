"""``rover-fw run`` on "hardware": real drivers on real wires, CLIP on an OpenCV camera.

The far ends of the wires are the simulator's devices (ESC node on a virtual CAN bus
in this process, MAVLink vehicle on loopback UDP, LD06 in a pty); the camera is a
video file through OpenCV and perception is CLIP with random weights exported to
ONNX, so this is the command a rover runs, minus the hardware. It records in the ros2
profile, read back by the firmware's reader and by rosbags.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from rosbags.rosbag2 import Reader

from hal.perception import Perception
from hal.types import Pose
from rover_fw.cli import main
from rover_fw.runtime.recording_reader import Recording, read_recording

pytestmark = pytest.mark.slow


def _video(path: Path, frames: int = 40) -> Path:
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (320, 240))
    ramp = np.linspace(0, 255, 320, dtype=np.uint8)[None, :, None]
    for i in range(frames):
        writer.write(np.ascontiguousarray(np.broadcast_to(ramp, (240, 320, 3)) // (1 + i % 3)))
    writer.release()
    return path


def rec_poses(path: Path) -> list[Pose]:
    return list(read_recording(path, kinds={Pose}))


def test_run_command_drives_real_drivers_with_clip(
    bundled_map: Path, tiny_clip_onnx: Path, tmp_path: Path
) -> None:
    from rover_fw.config.schema import RoverConfig
    from rover_fw.perception.encoders.random_weights import TINY_MODEL
    from sim_hal.rig import SimRig

    rig = SimRig(RoverConfig(), bundled_map, target_at=None)
    try:
        rig.start()
        sim_devices = RoverConfig().with_devices(rig.device_strings()).devices
        video = _video(tmp_path / "corridor.avi")
        config = tmp_path / "rover.yaml"
        config.write_text(
            "devices:\n"
            f"  esc: '{sim_devices.esc}'\n"
            f"  fc: '{sim_devices.fc}'\n"
            f"  camera: 'opencv:{video}'\n"
            f"  lidar: '{sim_devices.lidar}'\n"
            "  clock: system\n"
            f"pipeline: {{encoder: onnx, model: {TINY_MODEL}, weights: '{tiny_clip_onnx}',"
            " device: cpu}\n"
            f"prompts: {{cache_dir: '{tmp_path / 'cache'}'}}\n"
            "gcs: {endpoint: null}\n"
            "recorder: {profile: ros2}\n"
        )
        code = main(
            [
                "run",
                "--config",
                str(config),
                "--target",
                "a brown teddy bear",
                "--timeout",
                "8",
                "--out",
                str(tmp_path / "out"),
            ]
        )
    finally:
        rig.close()
    assert code == 1  # stopped by --timeout, not a success
    report = (tmp_path / "out" / "report.md").read_text()
    assert "| perception | clip |" in report and "oracle" not in report
    recording = next((tmp_path / "out").glob("*.mcap"))
    rec = Recording(recording)
    perceptions = [r for r in rec if isinstance(r, Perception)]
    assert len(perceptions) >= 3 and {p.source for p in perceptions} == {"clip"}
    assert rec.counts["Frame"] >= 3 and rec.counts["Pose"] >= 3
    assert rec.errors == [] and rec.complete
    assert all(p.stamp > 0 and p.distance == p.distance for p in rec_poses(recording))
    with Reader(recording) as bag:  # rosbags: what ros2 bag info would list
        types = {c.topic: c.msgtype for c in bag.connections}
        assert types["/lidar"] == "sensor_msgs/msg/LaserScan"
        assert types["/odometry"] == "nav_msgs/msg/Odometry"
        assert types["/tf"] == "tf2_msgs/msg/TFMessage"
        assert bag.topics["/camera"].msgcount == rec.counts["Frame"]
        assert bag.topics["/map"].msgcount == 0  # a rover has no map
    assert rig.esc.commands_received > 50  # the DroneCAN driver kept the node commanded
