"""MAVLink (and DataFlash log) messages -> HAL attitude and IMU samples.

One handler serves the live link and the log replay, so recorded flights test
the exact conversion the rover runs. MAVLink reports attitude in NED with an FRD
body (yaw clockwise); the HAL uses REP-103 (x forward, y left, z up, yaw CCW),
so roll is kept and pitch, yaw and the y/z axes of the IMU change sign.

Units per message (MAVLink common.xml; ArduPilot fills RAW_IMU like SCALED_IMU):
RAW_IMU / SCALED_IMU* in mG and mrad/s, HIGHRES_IMU in m/s^2 and rad/s,
DataFlash ATT in degrees (yaw 0..360 clockwise), DataFlash IMU in m/s^2 and rad/s.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from drivers.fc.mavlink2 import dialect
from hal.interfaces import DeviceHealth
from hal.types import Attitude, ImuSample, wrap_angle

STANDARD_GRAVITY = 9.80665
_ANGLE_LIMIT = math.pi + 1e-3
_MG = STANDARD_GRAVITY / 1000.0  # m/s^2 per milli-g
_MRAD = 1e-3  # rad/s per mrad/s

IMU_MESSAGES = ("RAW_IMU", "SCALED_IMU", "SCALED_IMU2", "SCALED_IMU3", "HIGHRES_IMU")

#: Heartbeat types that are not an autopilot (ground stations, companions, gimbals).
_NOT_AUTOPILOT_TYPES = frozenset(
    {
        dialect().MAV_TYPE_GCS,
        dialect().MAV_TYPE_ONBOARD_CONTROLLER,
        dialect().MAV_TYPE_GIMBAL,
        dialect().MAV_TYPE_ADSB,
        dialect().MAV_TYPE_CAMERA,
    }
)


class MessageError(ValueError):
    """A decoded message whose values are unusable (non-finite or out of range)."""


@dataclass(frozen=True)
class CommandAck:
    """A COMMAND_ACK as received: which command, the MAV_RESULT, and when."""

    command: int
    result: int
    stamp: float


def _finite(name: str, *values: float) -> None:
    if not all(math.isfinite(v) for v in values):
        raise MessageError(f"{name} carries a non-finite value: {values}")


def _frd_to_flu(x: float, y: float, z: float) -> tuple[float, float, float]:
    return (float(x), -float(y), -float(z))


class MavlinkMessageHandler:
    """Keeps the newest attitude, IMU sample, autopilot heartbeat and command acks.

    ``handle`` never raises: bad data and unusable values are counted in
    ``health`` under a name per cause, with the reason kept as the last error.
    """

    def __init__(
        self,
        health: DeviceHealth,
        target_system: int | None = None,
        imu_message: str = "RAW_IMU",
    ) -> None:
        if imu_message not in IMU_MESSAGES:
            raise ValueError(f"imu_message {imu_message!r} is not one of {IMU_MESSAGES}")
        self.health = health
        self.target_system = target_system
        self._lock = threading.Lock()
        self._attitude: Attitude | None = None
        self._imu: ImuSample | None = None
        self._heartbeat_stamp: float | None = None
        self._autopilot_component: int | None = None
        self._acks: dict[int, CommandAck] = {}
        self._dispatch: dict[str, Callable[[Any, float], None]] = {
            "HEARTBEAT": self._on_heartbeat,
            "ATTITUDE": self._on_attitude,
            "COMMAND_ACK": self._on_command_ack,
            "ATT": self._on_df_att,
            "IMU": self._on_df_imu,
            # one IMU message only: autopilots stream several IMUs, each with its own bias
            imu_message: (
                self._on_highres_imu if imu_message == "HIGHRES_IMU" else self._on_scaled_imu
            ),
        }

    # -- newest values -------------------------------------------------------
    def attitude(self) -> Attitude | None:
        with self._lock:
            return self._attitude

    def imu(self) -> ImuSample | None:
        with self._lock:
            return self._imu

    def heartbeat_stamp(self) -> float | None:
        """Receive time of the newest autopilot heartbeat of the target system."""
        with self._lock:
            return self._heartbeat_stamp

    def autopilot_component(self) -> int | None:
        with self._lock:
            return self._autopilot_component

    def ack(self, command: int) -> CommandAck | None:
        with self._lock:
            return self._acks.get(command)

    def clear_acks(self) -> None:
        with self._lock:
            self._acks.clear()

    # -- input -----------------------------------------------------------------
    def handle(self, msg: Any, stamp: float) -> None:
        """Take one decoded message received (or logged) at ``stamp``."""
        kind = msg.get_type()
        if kind == "BAD_DATA":
            self.health.error("bad_data", f"malformed MAVLink bytes: {msg.reason}")
            return
        self.health.count("messages")
        handler = self._dispatch.get(kind)
        if handler is None:
            return
        if self.target_system is not None and self._source_system(msg) not in (
            None,
            self.target_system,
        ):
            self.health.count("other_system")
            return
        try:
            handler(msg, stamp)
        except (MessageError, AttributeError, TypeError) as exc:
            self.health.error("invalid_message", f"{kind}: {exc}")

    @staticmethod
    def _source_system(msg: Any) -> int | None:
        getter = getattr(msg, "get_srcSystem", None)
        return int(getter()) if getter is not None else None

    def _on_heartbeat(self, msg: Any, stamp: float) -> None:
        if msg.type in _NOT_AUTOPILOT_TYPES or msg.autopilot == dialect().MAV_AUTOPILOT_INVALID:
            self.health.count("foreign_heartbeat")
            return
        self.health.count("heartbeat")
        with self._lock:
            self._heartbeat_stamp = stamp
            self._autopilot_component = int(msg.get_srcComponent())

    def _store_attitude(
        self, roll: float, pitch: float, yaw: float, rate: float, stamp: float
    ) -> None:
        _finite("attitude", roll, pitch, yaw)
        if max(abs(roll), abs(pitch), abs(yaw)) > _ANGLE_LIMIT:
            raise MessageError(f"attitude angle outside [-pi, pi]: {(roll, pitch, yaw)}")
        attitude = Attitude(roll=roll, pitch=pitch, yaw=wrap_angle(yaw), yaw_rate=rate, stamp=stamp)
        self.health.count("attitude")
        with self._lock:
            self._attitude = attitude

    def _store_imu(
        self, accel: tuple[float, float, float], gyro: tuple[float, float, float], stamp: float
    ) -> None:
        _finite("IMU", *accel, *gyro)
        self.health.count("imu")
        with self._lock:
            self._imu = ImuSample(accel=accel, gyro=gyro, stamp=stamp)

    def _on_attitude(self, msg: Any, stamp: float) -> None:
        _finite("ATTITUDE yawspeed", msg.yawspeed)
        self._store_attitude(msg.roll, -msg.pitch, -msg.yaw, -float(msg.yawspeed), stamp)

    def _on_scaled_imu(self, msg: Any, stamp: float) -> None:
        accel = _frd_to_flu(msg.xacc * _MG, msg.yacc * _MG, msg.zacc * _MG)
        gyro = _frd_to_flu(msg.xgyro * _MRAD, msg.ygyro * _MRAD, msg.zgyro * _MRAD)
        self._store_imu(accel, gyro, stamp)

    def _on_highres_imu(self, msg: Any, stamp: float) -> None:
        accel = _frd_to_flu(msg.xacc, msg.yacc, msg.zacc)
        gyro = _frd_to_flu(msg.xgyro, msg.ygyro, msg.zgyro)
        self._store_imu(accel, gyro, stamp)

    def _on_command_ack(self, msg: Any, stamp: float) -> None:
        self.health.count("command_ack")
        with self._lock:
            self._acks[int(msg.command)] = CommandAck(int(msg.command), int(msg.result), stamp)

    def _on_df_att(self, msg: Any, stamp: float) -> None:
        """DataFlash ATT: degrees; the yaw rate comes from the newest DataFlash IMU gyro."""
        imu = self.imu()
        rate = imu.gyro[2] if imu is not None else math.nan
        self._store_attitude(
            math.radians(msg.Roll),
            -math.radians(msg.Pitch),
            wrap_angle(-math.radians(msg.Yaw)),
            rate,
            stamp,
        )

    def _on_df_imu(self, msg: Any, stamp: float) -> None:
        if getattr(msg, "I", 0) != 0:  # newer logs multiplex IMU instances in one type
            return
        accel = _frd_to_flu(msg.AccX, msg.AccY, msg.AccZ)
        gyro = _frd_to_flu(msg.GyrX, msg.GyrY, msg.GyrZ)
        self._store_imu(accel, gyro, stamp)
