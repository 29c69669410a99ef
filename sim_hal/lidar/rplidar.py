"""SLAMTEC RPLIDAR A1 serial protocol (legacy SCAN mode), from SLAMTEC's protocol document.

Host requests are ``0xA5 cmd``: SCAN 0x20, FORCE_SCAN 0x21, STOP 0x25. SCAN is
answered by the response descriptor ``A5 5A 05 00 00 40 81`` (5-byte nodes,
multiple responses, type 0x81), then one 5-byte node per sample:
byte 0 = quality << 2 | !S << 1 | S (S marks the first node of a revolution),
bytes 1-2 = angle_q6 << 1 | C (C = 1, the check bit), bytes 3-4 = distance in
mm x 4 (0 = no return). Angles grow clockwise seen from above.
"""

from __future__ import annotations

import struct

SYNC = 0xA5
CMD_SCAN = 0x20
CMD_FORCE_SCAN = 0x21
CMD_STOP = 0x25
CMD_RESET = 0x40
NODE_SIZE = 5


def rplidar_scan_descriptor() -> bytes:
    """The 7-byte descriptor that precedes the node stream."""
    size_and_mode = NODE_SIZE | (0x1 << 30)  # 30-bit length 5, send mode 1 (multiple)
    return bytes([SYNC, 0x5A]) + struct.pack("<I", size_and_mode) + bytes([0x81])


def encode_rplidar_node(angle_deg: float, distance_mm: float, quality: int, start: bool) -> bytes:
    """One measurement node; ``start`` marks the first node of a revolution."""
    s = 1 if start else 0
    byte0 = (max(0, min(63, int(quality))) << 2) | ((1 - s) << 1) | s
    angle_q6 = round((angle_deg % 360.0) * 64) & 0x7FFF
    distance_q2 = max(0, min(0xFFFF, round(distance_mm * 4)))
    return bytes([byte0]) + struct.pack("<HH", (angle_q6 << 1) | 1, distance_q2)
