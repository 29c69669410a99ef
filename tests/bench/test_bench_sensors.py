"""Sensor-path benchmarks: LiDAR framing, MAVLink handling, odometry, pixel conversion.

Run with ``make bench``. Each is the work one device thread (or the control loop)
does per unit of input, so it can be compared with the input rate: an LD06
revolution every 100 ms, ATTITUDE every 20 ms, ESC telemetry every 20 ms, a frame
every 66 ms.
"""

from __future__ import annotations

import numpy as np
import pytest

from drivers.camera.pixels import to_image
from drivers.fc.mavlink2 import dialect
from drivers.fc.mavlink_decoder import MavlinkMessageHandler
from drivers.lidar.framing import Ld06Framer, RplidarFramer
from hal.interfaces import DeviceHealth
from hal.settings import Geometry
from hal.types import Attitude, EscTelemetry
from rover_fw.odometry import Odometry
from sim_hal.lidar import encode_ld06_packet, encode_rplidar_node, rplidar_scan_descriptor

pytestmark = pytest.mark.bench


def test_bench_ld06_revolution(benchmark) -> None:
    packets = b"".join(
        encode_ld06_packet(
            3600, k * 9.47, k * 9.47 + 8.68, [1500] * 12, intensities=[200] * 12, timestamp_ms=k
        )
        for k in range(38)
    )
    samples = benchmark(lambda: Ld06Framer(DeviceHealth()).feed(packets))
    assert len(samples) == 456


def test_bench_rplidar_revolution(benchmark) -> None:
    stream = rplidar_scan_descriptor() + b"".join(
        encode_rplidar_node(float(k), 1500.0, 47, k == 0) for k in range(360)
    )
    samples = benchmark(lambda: RplidarFramer(DeviceHealth()).feed(stream))
    assert len(samples) == 360


def test_bench_mavlink_attitude_handling(benchmark) -> None:
    mav = dialect().MAVLink(None, srcSystem=1, srcComponent=1)
    raw = b"".join(mav.attitude_encode(k, 0, 0, 0.1, 0, 0, 0).pack(mav) for k in range(100))
    handler = MavlinkMessageHandler(DeviceHealth())

    def run() -> None:
        parser = dialect().MAVLink(None)
        for msg in parser.parse_buffer(raw) or []:
            handler.handle(msg, 0.0)

    benchmark(run)
    assert handler.attitude() is not None


def test_bench_odometry_step(benchmark) -> None:
    odometry = Odometry(Geometry())
    state = {"t": 0.0}

    def step() -> None:
        state["t"] += 0.02
        t = state["t"]
        odometry.update_wheels([EscTelemetry(i, 1000.0, 12, 1, 30, 0, t) for i in range(4)])
        odometry.update_attitude(Attitude(0.0, 0.0, 0.0, 0.0, t + 0.001))

    benchmark(step)
    assert odometry.pose().distance > 0


def test_bench_bayer_640x480(benchmark) -> None:
    raw = np.random.default_rng(0).integers(0, 256, 640 * 480, dtype=np.uint8)
    image, _ = benchmark(lambda: to_image(raw, 640, 480, "BayerRG8"))
    assert image.shape == (480, 640, 3)
