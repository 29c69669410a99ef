"""LiDAR wire formats: our encoders against lds2d's decoders, framing and revolutions."""

from __future__ import annotations

import math

import numpy as np
import pytest
from lds2d.crc import crc8
from lds2d.drivers import ldrobot_ld14p, rplidar

from drivers.lidar.framing import Ld06Framer, RplidarFramer, Sample
from drivers.lidar.revolution import RevolutionAssembler
from hal.interfaces import DeviceHealth
from hal.settings import LidarSettings
from sim_hal.lidar import encode_ld06_packet, encode_rplidar_node, rplidar_scan_descriptor
from sim_hal.lidar.ld06 import PACKET_SIZE, crc8_bitwise


def _ld06(start: float, dist: list[int], stamp: int = 0) -> bytes:
    return encode_ld06_packet(
        3600.0, start, start + 11 * 0.8, dist, intensities=[200] * 12, timestamp_ms=stamp
    )


# The example frame of the LDROBOT LD06/LD19 development manual (section 3.3).
MANUAL_FRAME = bytes.fromhex(
    "542c6808ab7ee000e4dc00e2d900e5d500e3d300e4d000e9cd00e4ca00e2c700e9c500e5c200e5c000e5be823a1a50"
)
MANUAL_POINTS = [
    (224, 0xE4), (220, 0xE2), (217, 0xE5), (213, 0xE3), (211, 0xE4), (208, 0xE9),
    (205, 0xE4), (202, 0xE2), (199, 0xE9), (197, 0xE5), (194, 0xE5), (192, 0xE5),
]  # fmt: skip


def test_encoder_reproduces_the_manual_frame_byte_for_byte() -> None:
    frame = encode_ld06_packet(
        2152,
        324.27,
        334.70,
        [d for d, _ in MANUAL_POINTS],
        intensities=[i for _, i in MANUAL_POINTS],
        timestamp_ms=6714,
    )
    assert frame == MANUAL_FRAME
    assert crc8_bitwise(MANUAL_FRAME[:-1]) == 0x50 == crc8(MANUAL_FRAME[:-1])


def test_bitwise_crc_matches_the_lds2d_table() -> None:
    rng = np.random.default_rng(1)
    for _ in range(50):
        data = rng.integers(0, 256, 46, dtype=np.uint8).tobytes()
        assert crc8_bitwise(data) == crc8(data)


def test_ld06_packet_round_trips_through_lds2d() -> None:
    dist = [100 * (i + 1) for i in range(12)]
    packet = _ld06(10.0, dist, stamp=29999)
    assert len(packet) == PACKET_SIZE and packet[:2] == b"\x54\x2c"
    freq, points = ldrobot_ld14p.parse_packet(packet)
    assert freq == pytest.approx(10.0)
    assert [p.dist_mm for p in points] == dist
    assert points[0].angle_deg == pytest.approx(10.0)
    assert points[-1].angle_deg == pytest.approx(18.8)


def test_rplidar_node_round_trips_through_lds2d() -> None:
    node = encode_rplidar_node(123.45, 2500.0, 47, start=True)
    assert rplidar.node_ok(node)
    point, start = rplidar.parse_node(node)
    assert start
    assert point.angle_deg == pytest.approx(123.45, abs=1 / 64)
    assert point.dist_mm == 2500 and point.quality == 47
    assert rplidar_scan_descriptor() == bytes.fromhex("a55a0500004081")


def test_ld06_framer_survives_split_reads_garbage_and_bad_crc() -> None:
    health = DeviceHealth()
    framer = Ld06Framer(health)
    good = [_ld06(10.0 * k, [1000 + k] * 12) for k in range(4)]
    bad = bytearray(good[1])
    bad[20] ^= 0x10
    stream = b"\x01\x02\x03" + good[0] + bytes(bad) + b"\xaa" * 5 + good[2] + good[3]
    samples: list[Sample] = []
    for i in range(0, len(stream), 7):  # arbitrary read boundaries
        samples += framer.feed(stream[i : i + 7])
    assert [s.dist_mm for s in samples] == [1000] * 12 + [1002] * 12 + [1003] * 12
    snap = health.snapshot()
    assert snap["packets"] == 3
    assert snap["corrupt_packets"] == 1
    assert snap["garbage_bytes"] == 3 + PACKET_SIZE + 5
    assert health.rejected() == snap["corrupt_packets"] + snap["garbage_bytes"]  # rej_lidar
    assert "CRC" in str(health.last_error)


def test_rplidar_framer_needs_the_descriptor_and_resyncs_after_a_bad_node() -> None:
    health = DeviceHealth()
    framer = RplidarFramer(health)
    nodes = [encode_rplidar_node(float(k), 1000.0 + k, 40, k == 0) for k in range(10)]
    bad = bytearray(nodes[4])
    bad[0] &= 0xFC
    stream = b"\x00\x11" + rplidar_scan_descriptor() + b"".join(nodes[:4]) + bytes(bad)
    stream += b"".join(nodes[5:])
    samples = framer.feed(stream[:9]) + framer.feed(stream[9:])
    assert [s.dist_mm for s in samples] == [1000, 1001, 1002, 1003, 1005, 1006, 1007, 1008, 1009]
    assert samples[0].starts_revolution and not samples[1].starts_revolution
    assert health.snapshot()["corrupt_packets"] == 1


def test_rplidar_framer_rejects_a_misaligned_stream() -> None:
    """Without the descriptor's alignment, offset windows must not be taken as nodes."""
    health = DeviceHealth()
    framer = RplidarFramer(health)
    nodes = b"".join(encode_rplidar_node(k * 0.9, 1500.0, 40, k == 0) for k in range(200))
    framer.feed(rplidar_scan_descriptor())
    samples = framer.feed(b"\x07" + nodes[1:])  # lose one byte: every window is off by one
    assert len(samples) >= 190
    assert all(abs(s.dist_mm - 1500) <= 1 for s in samples)


def _revolutions(settings: LidarSettings, revs: int = 3) -> list:
    health = DeviceHealth()
    assembler = RevolutionAssembler(settings, health)
    scans = []
    for r in range(revs):
        samples = [Sample(a, 2000, 100) for a in np.arange(0.5, 360.0, 1.0)]
        samples[90] = Sample(samples[90].angle_deg, 0, 0)  # no return at 90.5 deg clockwise
        scans += assembler.add(samples, float(r))
    return scans


def test_revolutions_are_ccw_from_rover_forward_with_mount_yaw() -> None:
    scans = _revolutions(LidarSettings(mount_yaw_deg=90.0))
    assert len(scans) == 1  # the first revolution is partial; the last is still open
    scan = scans[0]
    assert len(scan.angles) == 360
    assert np.all(np.diff(scan.angles) > 0)
    assert scan.angles[0] > -math.pi and scan.angles[-1] <= math.pi
    # device 90.5 deg clockwise, sensor turned 90 deg CCW on the rover: -0.5 deg
    missing = scan.angles[np.isnan(scan.ranges)]
    assert missing == pytest.approx([math.radians(-0.5)])


def test_range_limits_turn_returns_into_nan() -> None:
    scan = _revolutions(LidarSettings(max_range_m=1.5))[0]
    assert np.all(np.isnan(scan.ranges))
    scan = _revolutions(LidarSettings(min_range_m=0.0, max_range_m=12.0))[0]
    assert np.nanmin(scan.ranges) == pytest.approx(2.0) and np.isnan(scan.ranges).sum() == 1


def test_short_revolutions_are_dropped_and_counted() -> None:
    health = DeviceHealth()
    assembler = RevolutionAssembler(LidarSettings(min_points_per_scan=20), health)
    assembler.add([Sample(350.0, 1000, 1)], 0.0)
    three = [Sample(a, 1000, 1) for a in (10.0, 200.0, 300.0)]
    assert assembler.add(three, 0.1) == []  # the wrap ends the partial first revolution
    assert assembler.add([Sample(5.0, 1000, 1)], 0.2) == []  # a 3-sample revolution
    assert health.snapshot()["short_scans"] == 1
