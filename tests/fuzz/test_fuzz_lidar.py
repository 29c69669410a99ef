"""Serial bytes into both LiDAR framings and the revolution assembler.

Streams are built from valid packets (LD06) or nodes after a scan descriptor
(RPLIDAR) with any field values, the same damaged byte by byte, and junk (with the
sync bytes mixed in), cut at random points as serial reads cut them. Every byte fed
is accounted: in a packet or node, in a descriptor, counted as garbage, or still held
for the rest of a packet (the framers' buffer, read here white-box).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from support.fuzzing import FUZZ, mutated

from drivers.lidar.framing import (
    LD_PACKET_SIZE,
    RP_DESCRIPTOR_SIZE,
    RP_NODE_SIZE,
    Ld06Framer,
    RplidarFramer,
    Sample,
)
from drivers.lidar.revolution import MAX_POINTS_PER_SCAN, RevolutionAssembler
from hal.interfaces import DeviceHealth
from hal.settings import LidarSettings
from sim_hal.lidar.ld06 import POINTS_PER_PACKET, encode_ld06_packet
from sim_hal.lidar.rplidar import encode_rplidar_node, rplidar_scan_descriptor

pytestmark = pytest.mark.fuzz

SETTINGS = LidarSettings()
angles = st.floats(0, 359.99)
ld06_packets = st.builds(
    lambda speed, start, end, dist, inten, ts: encode_ld06_packet(
        speed, start, end, dist, intensities=inten, timestamp_ms=ts
    ),
    st.floats(0, 65535),
    angles,
    angles,
    st.lists(st.integers(0, 0xFFFF), min_size=POINTS_PER_PACKET, max_size=POINTS_PER_PACKET),
    st.lists(st.integers(0, 255), min_size=POINTS_PER_PACKET, max_size=POINTS_PER_PACKET),
    st.integers(0, 29999),
)
rp_nodes = st.builds(
    encode_rplidar_node, angles, st.floats(0, 16000), st.integers(0, 63), st.booleans()
)


def junk(sync: bytes) -> st.SearchStrategy[bytes]:
    """Random bytes, now and then holding the framing's sync bytes."""
    return st.lists(st.binary(max_size=24) | st.just(sync), max_size=4).map(b"".join)


def stream(*parts: st.SearchStrategy[bytes]) -> st.SearchStrategy[bytes]:
    return st.lists(st.one_of(*parts), max_size=12).map(b"".join)


@st.composite
def reads(draw: st.DrawFn, data: bytes) -> list[bytes]:
    """``data`` cut where serial reads might end."""
    cuts = sorted(draw(st.lists(st.integers(0, len(data)), max_size=6)))
    return [data[a:b] for a, b in zip([0, *cuts], [*cuts, len(data)], strict=True)]


def _check_samples(samples: list[Sample]) -> None:
    for s in samples:
        assert 0.0 <= s.angle_deg < 360.0 and 0 <= s.dist_mm <= 0xFFFF and s.intensity >= 0


def _check_scans(assembler: RevolutionAssembler, samples: list[Sample], stamp: float) -> None:
    for scan in assembler.add(samples, stamp):
        assert SETTINGS.min_points_per_scan <= len(scan.angles) <= MAX_POINTS_PER_SCAN
        assert np.all(np.diff(scan.angles) >= 0)
        assert np.all((scan.angles > -math.pi) & (scan.angles <= math.pi))
        valid = scan.ranges[np.isfinite(scan.ranges)]
        assert np.all((valid >= SETTINGS.min_range_m) & (valid <= SETTINGS.max_range_m))
    assert len(assembler._samples) <= MAX_POINTS_PER_SCAN


def _frame_all(
    framer_type: type[Ld06Framer] | type[RplidarFramer], chunks: list[bytes]
) -> tuple[dict[str, int], int]:
    """Feed ``chunks`` through a new framer and assembler, checking all that comes out.

    Returns the counters and how many bytes the framer still holds for a packet's rest.
    """
    health = DeviceHealth()
    framer = framer_type(health)
    assembler = RevolutionAssembler(SETTINGS, health)
    for i, chunk in enumerate(chunks):
        samples = framer.feed(chunk)
        _check_samples(samples)
        _check_scans(assembler, samples, float(i))
    return health.snapshot(), len(framer._buf)


@FUZZ
@given(
    stream(ld06_packets, mutated(ld06_packets), junk(bytes([0x54, 0x2C]))).flatmap(reads),
)
def test_ld06_every_byte_is_a_packet_garbage_or_waiting(chunks: list[bytes]) -> None:
    counts, waiting = _frame_all(Ld06Framer, chunks)
    accounted = counts.get("garbage_bytes", 0) + LD_PACKET_SIZE * counts.get("packets", 0)
    assert accounted + waiting == sum(map(len, chunks))
    assert waiting < LD_PACKET_SIZE


@FUZZ
@given(st.lists(ld06_packets, min_size=1, max_size=8).flatmap(lambda p: reads(b"".join(p))))
def test_ld06_clean_stream_decodes_every_packet(chunks: list[bytes]) -> None:
    health = DeviceHealth()
    framer = Ld06Framer(health)
    decoded = sum(len(framer.feed(chunk)) for chunk in chunks)
    total = sum(map(len, chunks))
    assert decoded == POINTS_PER_PACKET * total // LD_PACKET_SIZE
    assert "corrupt_packets" not in health.snapshot() and "garbage_bytes" not in health.snapshot()


@FUZZ
@given(
    stream(
        st.just(rplidar_scan_descriptor()),
        rp_nodes,
        mutated(rp_nodes),
        junk(bytes([0xA5, 0x5A])),
    ).flatmap(reads)
)
def test_rplidar_every_byte_is_a_node_descriptor_garbage_or_waiting(chunks: list[bytes]) -> None:
    counts, waiting = _frame_all(RplidarFramer, chunks)
    descriptors = counts.get("descriptors", 0) + counts.get("unexpected_response", 0)
    accounted = (
        counts.get("garbage_bytes", 0)
        + RP_NODE_SIZE * counts.get("packets", 0)
        + RP_DESCRIPTOR_SIZE * descriptors
    )
    assert accounted + waiting == sum(map(len, chunks))


@FUZZ
@given(
    st.lists(
        st.tuples(st.floats(0.05, 1.0), st.floats(50, 16000), st.integers(0, 63)),
        min_size=2,  # the first node after a descriptor is taken once a successor confirms it
        max_size=60,
    )
)
def test_rplidar_clean_sweep_decodes_every_node(steps: list[tuple[float, float, int]]) -> None:
    angle, nodes = 10.0, []
    for step, dist, quality in steps:  # a head turning one way, under one revolution
        angle += step
        nodes.append(encode_rplidar_node(angle, dist, quality, start=False))
    health = DeviceHealth()
    framer = RplidarFramer(health)
    samples = framer.feed(rplidar_scan_descriptor() + b"".join(nodes))
    assert len(samples) == len(nodes) and health.snapshot().get("garbage_bytes", 0) == 0


def test_a_head_whose_angle_never_wraps_cannot_fill_memory() -> None:
    # the same valid packet over and over: no revolution ever ends
    packet = encode_ld06_packet(
        3600, 10.0, 20.0, [1000] * 12, intensities=[200] * 12, timestamp_ms=0
    )
    health = DeviceHealth()
    framer = Ld06Framer(health)
    assembler = RevolutionAssembler(SETTINGS, health)
    for i in range(2 * MAX_POINTS_PER_SCAN // POINTS_PER_PACKET):
        assert assembler.add(framer.feed(packet), float(i)) == []
        assert len(assembler._samples) <= MAX_POINTS_PER_SCAN
    assert health.snapshot().get("long_scans") == 1
