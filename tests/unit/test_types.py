"""HAL data types refuse values that would be unsafe downstream."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hal.interfaces import DeviceHealth
from hal.types import ColorOrder, Frame, LaserScan, WheelCommand


def test_wheel_command_rejects_out_of_range_and_nan() -> None:
    with pytest.raises(ValueError, match="front_right throttle 1.5"):
        WheelCommand((0.0, 1.5, 0.0, 0.0))
    with pytest.raises(ValueError, match="rear_right"):
        WheelCommand((0.0, 0.0, 0.0, math.nan))
    with pytest.raises(ValueError, match="needs 4"):
        WheelCommand((0.0, 0.0, 0.0))  # type: ignore[arg-type]
    assert WheelCommand.stop().is_zero()


def test_frame_checks_shape_and_gives_rgb_view() -> None:
    bgr = np.zeros((4, 5, 3), np.uint8)
    bgr[..., 0] = 255  # blue in BGR
    frame = Frame(bgr, stamp=1.0, color_order=ColorOrder.BGR)
    assert frame.rgb()[0, 0].tolist() == [0, 0, 255]
    assert (frame.width, frame.height) == (5, 4)
    with pytest.raises(ValueError, match="HxWx3"):
        Frame(np.zeros((4, 5), np.uint8), stamp=0.0)
    with pytest.raises(ValueError, match="uint8"):
        Frame(np.zeros((4, 5, 3), np.float32), stamp=0.0)


def test_laser_scan_shapes_must_match() -> None:
    with pytest.raises(ValueError, match="differ"):
        LaserScan(np.zeros(3), np.zeros(4), stamp=0.0)


def test_device_health_counts_errors() -> None:
    health = DeviceHealth()
    health.error("crc", "bad crc in packet 3")
    health.error("crc", "bad crc in packet 9")
    health.count("frames")
    health.reject("junk_bytes", 5)
    assert health.snapshot() == {"crc": 2, "frames": 1, "junk_bytes": 5}
    assert health.last_error == "bad crc in packet 9"
    assert health.rejected() == 2 + 5  # errors and rejects, not traffic (telemetry: rej_*)
