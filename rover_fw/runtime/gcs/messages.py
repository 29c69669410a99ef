"""Snapshot -> MAVLink messages; pure functions, so every field is unit-testable.

Frames: our odometry frame is x forward, y left, yaw CCW (REP 103); MAVLink's
local frame is NED (x north ~ forward, y east = right, yaw clockwise), so y,
vy, yaw and yaw rate change sign on the way out. No GPS: no GLOBAL_POSITION_INT.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from hal.perception import Perception
from hal.types import WHEEL_NAMES
from rover_fw.runtime.gcs.modes import base_mode, custom_mode, system_status
from rover_fw.runtime.gcs.snapshot import TelemetrySnapshot

Message = mavlink.MAVLink_message

#: health name -> SYS_STATUS sensor bits it stands for
SENSOR_BITS: dict[str, int] = {
    "fc": mavlink.MAV_SYS_STATUS_AHRS
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL,
    "esc": mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS,
    "lidar": mavlink.MAV_SYS_STATUS_SENSOR_LASER_POSITION | mavlink.MAV_SYS_STATUS_SENSOR_PROXIMITY,
    "camera": mavlink.MAV_SYS_STATUS_SENSOR_VISION_POSITION,
    "recorder": mavlink.MAV_SYS_STATUS_LOGGING,
    "supervisor": mavlink.MAV_SYS_STATUS_PREARM_CHECK,
}
#: NAMED_VALUE_FLOAT prefix of each score grid (name = PREFIX_ROW_COL, at most 10 chars)
SCORE_PREFIX: dict[str, str] = {"navigability": "nav", "target": "tgt", "familiarity": "fam"}
#: NAMED_VALUE_FLOAT name of each wheel's signed motor rpm
RPM_NAMES: tuple[str, ...] = tuple(
    "rpm_" + "".join(word[0] for word in name.split("_")) for name in WHEEL_NAMES
)
OBSTACLE_NAME = "obstacle_m"
#: NAMED_VALUE_INT name of each driver's reject count (snapshot.REJECT_NAMES)
REJECT_PREFIX = "rej_"
INT32_MAX = 2**31 - 1
NAME_MAX = 10  # characters in a NAMED_VALUE_* name
STATUSTEXT_CHUNK = 50  # characters per STATUSTEXT (MAVLink 2 chains longer ones by id)
UINT16_MAX = 65535


def heartbeat(snapshot: TelemetrySnapshot) -> Message:
    return mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_GROUND_ROVER,
        mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
        base_mode(snapshot.state, snapshot.moving),
        custom_mode(snapshot.state),
        system_status(snapshot.state, snapshot.halt_reason is not None),
        3,
    )


def battery_voltage(snapshot: TelemetrySnapshot) -> float | None:
    """Mean bus voltage over the ESCs reporting one (they share the battery)."""
    volts = [t.voltage for t in snapshot.esc if t is not None and math.isfinite(t.voltage)]
    return sum(volts) / len(volts) if volts else None


def sys_status(snapshot: TelemetrySnapshot, errors_comm: int) -> Message:
    present = enabled = healthy = 0
    for name, ok in snapshot.health.items():
        bits = SENSOR_BITS[name]
        present |= bits
        enabled |= bits
        if ok:
            healthy |= bits
    volts = battery_voltage(snapshot)
    currents = [t.current for t in snapshot.esc if t is not None and math.isfinite(t.current)]
    if volts is not None:
        bit = mavlink.MAV_SYS_STATUS_SENSOR_BATTERY
        present, enabled, healthy = present | bit, enabled | bit, healthy | bit
    return mavlink.MAVLink_sys_status_message(
        present,
        enabled,
        healthy,
        0,  # load: not measured
        UINT16_MAX if volts is None else min(UINT16_MAX - 1, max(0, round(volts * 1000))),
        -1 if not currents else min(32767, max(0, round(sum(currents) * 100))),
        -1,  # battery_remaining: unknown without a battery model
        0,
        min(UINT16_MAX, errors_comm),
        0,
        0,
        0,
        0,
    )


def _heading_ccw(snapshot: TelemetrySnapshot) -> float | None:
    if snapshot.attitude is not None:
        return snapshot.attitude.yaw
    return snapshot.pose.yaw if snapshot.pose is not None else None


def heading_deg(yaw_ccw: float) -> int:
    """Compass-style heading 0..359 (clockwise) of a CCW yaw in radians."""
    return round(math.degrees(-yaw_ccw)) % 360


def attitude(snapshot: TelemetrySnapshot, time_boot_ms: int) -> Message | None:
    att = snapshot.attitude
    if att is None:
        return None
    nan = float("nan")  # roll and pitch rates are not measured by the Attitude sample
    return mavlink.MAVLink_attitude_message(
        time_boot_ms, att.roll, att.pitch, -att.yaw, nan, nan, -att.yaw_rate
    )


def vfr_hud(snapshot: TelemetrySnapshot) -> Message | None:
    yaw = _heading_ccw(snapshot)
    if yaw is None:
        return None
    speed = math.hypot(snapshot.pose.vx, snapshot.pose.vy) if snapshot.pose is not None else 0.0
    cmd = snapshot.wheel_command
    throttle = round(100 * max(abs(t) for t in cmd.throttle)) if cmd is not None else 0
    return mavlink.MAVLink_vfr_hud_message(speed, speed, heading_deg(yaw), throttle, 0.0, 0.0)


def local_position_ned(snapshot: TelemetrySnapshot, time_boot_ms: int) -> Message | None:
    pose = snapshot.pose
    if pose is None:
        return None
    return mavlink.MAVLink_local_position_ned_message(
        time_boot_ms, pose.x, -pose.y, 0.0, pose.vx, -pose.vy, 0.0
    )


def _value_name(kind: str, name: str) -> bytes:
    if len(name) > NAME_MAX:
        raise ValueError(f"{kind} name {name!r} is longer than {NAME_MAX} characters")
    return name.encode("ascii")


def named_float(time_boot_ms: int, name: str, value: float) -> Message:
    return mavlink.MAVLink_named_value_float_message(
        time_boot_ms, _value_name("NAMED_VALUE_FLOAT", name), value
    )


def named_int(time_boot_ms: int, name: str, value: int) -> Message:
    """NAMED_VALUE_INT, the value clamped to int32 (counters only grow)."""
    return mavlink.MAVLink_named_value_int_message(
        time_boot_ms, _value_name("NAMED_VALUE_INT", name), min(max(value, 0), INT32_MAX)
    )


def wheel_values(snapshot: TelemetrySnapshot, time_boot_ms: int) -> Iterator[Message]:
    """Signed motor rpm per wheel with telemetry, and the nearest LiDAR return."""
    for name, telem in zip(RPM_NAMES, snapshot.esc, strict=False):
        if telem is not None:
            yield named_float(time_boot_ms, name, telem.rpm)
    if snapshot.nearest_obstacle_m is not None:
        yield named_float(time_boot_ms, OBSTACLE_NAME, snapshot.nearest_obstacle_m)


def reject_values(snapshot: TelemetrySnapshot, time_boot_ms: int) -> Iterator[Message]:
    """``rej_esc``, ``rej_fc``, ``rej_lidar``, ``rej_camera``: each driver's reject count."""
    for name, count in snapshot.rejects.items():
        yield named_int(time_boot_ms, REJECT_PREFIX + name, count)


def tile_scores(perception: Perception, time_boot_ms: int) -> Iterator[Message]:
    """One NAMED_VALUE_FLOAT per tile and grid: ``nav_0_2`` = navigability, near row, right."""
    for field, prefix in SCORE_PREFIX.items():
        grid: np.ndarray = getattr(perception, field)
        for (row, col), value in np.ndenumerate(grid):
            yield named_float(time_boot_ms, f"{prefix}_{row}_{col}", float(value))


def statustext(text: str, severity: int, chunk_id: int) -> list[Message]:
    """STATUSTEXT, split into 50-character chunks sharing ``chunk_id`` when longer."""
    raw = text.encode("ascii", errors="replace")
    if len(raw) <= STATUSTEXT_CHUNK:
        return [mavlink.MAVLink_statustext_message(severity, raw, 0, 0)]
    chunks = [raw[i : i + STATUSTEXT_CHUNK] for i in range(0, len(raw), STATUSTEXT_CHUNK)]
    if len(chunks[-1]) == STATUSTEXT_CHUNK:
        chunks.append(b"")  # a short chunk ends the text for the receiver
    return [
        mavlink.MAVLink_statustext_message(severity, chunk, chunk_id, seq)
        for seq, chunk in enumerate(chunks)
    ]
