"""Recorded flights through the live message handler: .tlog (MAVLink) and .BIN (DataFlash).

pymavlink opens both kinds with ``mavlink_connection(path)``; each decoded message
goes to the same :class:`MavlinkMessageHandler` the live link uses, stamped with
its logged time, so a log tests the conversion the rover runs.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

from drivers.fc.mavlink2 import mavutil
from drivers.fc.mavlink_decoder import MavlinkMessageHandler
from hal.interfaces import DeviceHealth


def replay_log(
    path: str | Path, target_system: int | None = None, imu_message: str = "RAW_IMU"
) -> Iterator[tuple[Any, MavlinkMessageHandler]]:
    """Yield ``(message, handler)`` after the handler has taken each logged message."""
    if not Path(path).is_file():
        raise FileNotFoundError(f"MAVLink log {path} does not exist")
    conn = mavutil.mavlink_connection(str(path))
    handler = MavlinkMessageHandler(DeviceHealth(), target_system, imu_message)
    try:
        while (msg := conn.recv_msg()) is not None:
            handler.handle(msg, float(getattr(msg, "_timestamp", 0.0)))
            yield msg, handler
    finally:
        conn.close()
