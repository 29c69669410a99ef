"""LDROBOT LD06 / LD19 measurement packet, encoded from the LDROBOT protocol manual.

47 bytes, little-endian: 0x54 (header), 0x2C (type 1, 12 points), speed (deg/s,
u16), start angle (0.01 deg, u16), 12 x [distance (mm, u16), intensity (u8)],
end angle (0.01 deg, u16), timestamp (ms, u16, wraps at 30000), CRC-8.
The CRC is polynomial 0x4D, initial value 0, no reflection, no final xor; it is
computed bit by bit here, independent of the table the driver's decoder uses.
Angles grow clockwise seen from above, as on the device.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence

HEADER = 0x54
VER_LEN = 0x2C
POINTS_PER_PACKET = 12
PACKET_SIZE = 47
CRC_POLY = 0x4D
TIMESTAMP_WRAP_MS = 30000


def crc8_bitwise(data: bytes) -> int:
    """CRC-8/0x4D over ``data``, shifted one bit at a time."""
    crc = 0
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = ((crc << 1) ^ CRC_POLY) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc


def encode_ld06_packet(
    speed_dps: float,
    start_deg: float,
    end_deg: float,
    distances_mm: Sequence[int],
    *,
    intensities: Sequence[int],
    timestamp_ms: int,
) -> bytes:
    """One packet of 12 points spread evenly from ``start_deg`` to ``end_deg`` (clockwise)."""
    if len(distances_mm) != POINTS_PER_PACKET or len(intensities) != POINTS_PER_PACKET:
        raise ValueError(f"an LD06 packet carries exactly {POINTS_PER_PACKET} points")
    body = bytearray(
        struct.pack(
            "<BBHH", HEADER, VER_LEN, round(speed_dps) & 0xFFFF, round(start_deg * 100) % 36000
        )
    )
    for dist, intensity in zip(distances_mm, intensities, strict=True):
        body += struct.pack("<HB", max(0, min(0xFFFF, int(dist))), max(0, min(255, int(intensity))))
    body += struct.pack("<HH", round(end_deg * 100) % 36000, timestamp_ms % TIMESTAMP_WRAP_MS)
    return bytes(body) + bytes([crc8_bitwise(bytes(body))])
