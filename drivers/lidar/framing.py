"""Byte stream -> validated LiDAR samples, with every rejected byte accounted for.

The packet decoders and the CRC are lds2d's (``ldrobot_ld14p.parse_packet``,
``crc.crc8``, ``rplidar.node_ok`` / ``parse_node``). Its own read loops are not
used: they drop bad packets silently and block forever on a quiet port, and the
rover must count corruption (DeviceHealth) and stop its reader on demand. The
resync rule is lds2d's (drop one byte, look for the next header).
"""

from __future__ import annotations

from dataclasses import dataclass

from lds2d.core import ScanPoint
from lds2d.crc import crc8
from lds2d.drivers import ldrobot_ld14p, rplidar

from hal.interfaces import DeviceHealth

LD_HEADER = 0x54
LD_VER_LEN = 0x2C
LD_PACKET_SIZE = 47
RP_NODE_SIZE = 5
RP_DESCRIPTOR = bytes([0xA5, 0x5A])
RP_DESCRIPTOR_SIZE = 7
RP_MEASUREMENT = 0x81
RP_MAX_STEP_DEG = 5.0  # consecutive nodes of a spinning A1/C1 are ~0.5-1 deg apart
RP_MAX_GAP_DEG = 30.0  # largest angle lost to one resync
RP_FORGET_AFTER_BYTES = 200


@dataclass(frozen=True)
class Sample:
    """One decoded return: clockwise device angle, distance (0 = none), intensity."""

    angle_deg: float
    dist_mm: int
    intensity: int
    starts_revolution: bool = False  # RPLIDAR's S flag; the LD06 has none


class Ld06Framer:
    """LDROBOT LD06/LD19/LD14P/STL19P 47-byte packets."""

    def __init__(self, health: DeviceHealth) -> None:
        self.health = health
        self._buf = bytearray()

    def reset(self) -> None:
        """Drop a partial packet (the port was reopened)."""
        self._buf.clear()

    def feed(self, data: bytes) -> list[Sample]:
        self._buf += data
        out: list[Sample] = []
        buf = self._buf
        while len(buf) >= 2:
            start = buf.find(bytes([LD_HEADER, LD_VER_LEN]))
            if start < 0:
                keep = 1 if buf[-1] == LD_HEADER else 0
                self.health.reject("garbage_bytes", len(buf) - keep)
                del buf[: len(buf) - keep]
                break
            if start:
                self.health.reject("garbage_bytes", start)
                del buf[:start]
            if len(buf) < LD_PACKET_SIZE:
                break
            packet = bytes(buf[:LD_PACKET_SIZE])
            if crc8(packet[:-1]) != packet[-1]:
                self.health.error(
                    "corrupt_packets",
                    f"LD06 packet CRC {packet[-1]:#04x} != computed {crc8(packet[:-1]):#04x}",
                )
                self.health.reject("garbage_bytes")
                del buf[0]
                continue
            _freq, points = ldrobot_ld14p.parse_packet(packet)
            self.health.count("packets")
            out.extend(Sample(p.angle_deg, p.dist_mm, p.quality) for p in points)
            del buf[:LD_PACKET_SIZE]
        return out


class RplidarFramer:
    """SLAMTEC RPLIDAR A1/C1 legacy scan: a response descriptor, then 5-byte nodes."""

    def __init__(self, health: DeviceHealth) -> None:
        self.health = health
        self._buf = bytearray()
        self.descriptor_seen = False
        self._in_sync = False
        self._last_angle: float | None = None
        self._skipped = 0

    def reset(self) -> None:
        """Expect a new descriptor (after a SCAN request)."""
        self._buf.clear()
        self.descriptor_seen = False
        self._in_sync = False
        self._last_angle = None
        self._skipped = 0

    def feed(self, data: bytes) -> list[Sample]:
        self._buf += data
        if not self.descriptor_seen and not self._skip_descriptor():
            return []
        out: list[Sample] = []
        buf = self._buf
        while len(buf) >= RP_NODE_SIZE:
            if not self._in_sync:
                if len(buf) < 2 * RP_NODE_SIZE:
                    break
                if not self._aligned(bytes(buf[: 2 * RP_NODE_SIZE])):
                    self.health.reject("garbage_bytes")
                    del buf[0]
                    self._skipped += 1
                    if self._skipped > RP_FORGET_AFTER_BYTES:
                        self._last_angle = None  # too long lost: the sensor moved on
                    continue
            node = bytes(buf[:RP_NODE_SIZE])
            if not _node_valid(node):
                self.health.error(
                    "corrupt_packets", f"RPLIDAR node {node.hex()} fails its check bits"
                )
                self._in_sync = False
                continue
            point, start = rplidar.parse_node(node)
            self._in_sync = True
            self._last_angle = point.angle_deg
            self._skipped = 0
            self.health.count("packets")
            out.append(self._sample(point, start))
            del buf[:RP_NODE_SIZE]
        return out

    def _aligned(self, two_nodes: bytes) -> bool:
        """Whether this offset is a node boundary, judged while out of sync.

        The check bits alone pass a misaligned window one time in four, and over a
        smooth scene a misaligned stream stays self-consistent, so a candidate must
        also be followed by a valid node a small step on, lie a little ahead of the
        last good angle, and carry the start flag only near 0 deg, where revolutions
        begin.
        """
        first, second = two_nodes[:RP_NODE_SIZE], two_nodes[RP_NODE_SIZE:]
        if not (_node_valid(first) and _node_valid(second)):
            return False
        point, start = rplidar.parse_node(first)
        a = point.angle_deg
        b = rplidar.parse_node(second)[0].angle_deg
        if _angle_gap(a, b) > RP_MAX_STEP_DEG:
            return False
        if start and _angle_gap(a, 0.0) > RP_MAX_STEP_DEG:
            return False
        # the head turns one way: a resync lands a little ahead of the last good angle
        return self._last_angle is None or (a - self._last_angle) % 360.0 <= RP_MAX_GAP_DEG

    @staticmethod
    def _sample(point: ScanPoint, start: bool) -> Sample:
        return Sample(point.angle_deg, point.dist_mm, point.quality, start)

    def _skip_descriptor(self) -> bool:
        buf = self._buf
        while True:
            i = buf.find(RP_DESCRIPTOR)
            if i < 0:
                keep = 1 if buf[-1:] == RP_DESCRIPTOR[:1] else 0
                self.health.reject("garbage_bytes", len(buf) - keep)
                del buf[: len(buf) - keep]
                return False
            if i:
                self.health.reject("garbage_bytes", i)
                del buf[:i]
            if len(buf) < RP_DESCRIPTOR_SIZE:
                return False
            kind = buf[RP_DESCRIPTOR_SIZE - 1]
            del buf[:RP_DESCRIPTOR_SIZE]
            if kind == RP_MEASUREMENT:
                self.descriptor_seen = True
                self.health.count("descriptors")
                return True
            self.health.error("unexpected_response", f"RPLIDAR response type {kind:#04x}")


def _node_valid(node: bytes) -> bool:
    """lds2d's check bits, and an angle below 360 deg (a q6 angle never reaches 23040)."""
    return rplidar.node_ok(node) and rplidar.parse_node(node)[0].angle_deg < 360.0


def _angle_gap(a: float, b: float) -> float:
    """Absolute angle between two directions in degrees, in [0, 180]."""
    return abs((b - a + 180.0) % 360.0 - 180.0)
