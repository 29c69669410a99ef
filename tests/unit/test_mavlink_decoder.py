"""MAVLink messages -> HAL samples: frame conventions, units, and bad input counted."""

from __future__ import annotations

import math

import pytest

from drivers.fc.mavlink2 import dialect
from drivers.fc.mavlink_decoder import MavlinkMessageHandler
from hal.interfaces import DeviceHealth
from hal.types import wrap_angle


def _codec(system: int = 1, component: int = 1):
    mav = dialect().MAVLink(None, srcSystem=system, srcComponent=component)
    mav.robust_parsing = True
    return mav


def _decode(raw: bytes) -> list:
    return _codec().parse_buffer(raw) or []


def _feed(handler: MavlinkMessageHandler, raw: bytes, stamp: float = 1.0) -> None:
    for msg in _decode(raw):
        handler.handle(msg, stamp)


def test_attitude_is_converted_from_ned_to_ccw_yaw() -> None:
    handler = MavlinkMessageHandler(DeviceHealth(), target_system=1)
    mav = _codec()
    _feed(handler, mav.attitude_encode(1000, 0.1, 0.2, 0.5, 0.0, 0.0, 0.3).pack(mav), 7.5)
    att = handler.attitude()
    assert att is not None
    assert att.roll == pytest.approx(0.1)
    assert att.pitch == pytest.approx(-0.2)
    assert att.yaw == pytest.approx(-0.5)  # 0.5 rad clockwise = -0.5 rad CCW
    assert att.yaw_rate == pytest.approx(-0.3)
    assert att.stamp == 7.5


@pytest.mark.parametrize(
    ("message", "accel_scale", "gyro_scale"),
    [("RAW_IMU", 9.80665e-3, 1e-3), ("SCALED_IMU", 9.80665e-3, 1e-3), ("HIGHRES_IMU", 1, 1)],
)
def test_imu_units_and_axes(message: str, accel_scale: float, gyro_scale: float) -> None:
    handler = MavlinkMessageHandler(DeviceHealth(), imu_message=message)
    mav = _codec()
    a, g = (100, 200, -1000), (10, 20, 30)
    if message == "RAW_IMU":
        raw = mav.raw_imu_encode(5, *a, *g, 0, 0, 0).pack(mav)
    elif message == "SCALED_IMU":
        raw = mav.scaled_imu_encode(5, *a, *g, 0, 0, 0).pack(mav)
    else:
        raw = mav.highres_imu_encode(5, *a, *g, *([0.0] * 7), 0x3F).pack(mav)
    _feed(handler, raw)
    imu = handler.imu()
    assert imu is not None
    assert imu.accel == pytest.approx((100 * accel_scale, -200 * accel_scale, 1000 * accel_scale))
    assert imu.gyro == pytest.approx((10 * gyro_scale, -20 * gyro_scale, -30 * gyro_scale))


def test_only_the_configured_imu_message_is_used() -> None:
    handler = MavlinkMessageHandler(DeviceHealth(), imu_message="HIGHRES_IMU")
    mav = _codec()
    _feed(handler, mav.raw_imu_encode(5, 1, 2, 3, 4, 5, 6, 0, 0, 0).pack(mav))
    assert handler.imu() is None


def test_heartbeats_of_ground_stations_and_companions_do_not_count_as_the_autopilot() -> None:
    health = DeviceHealth()
    handler = MavlinkMessageHandler(health, target_system=1)
    m = dialect()
    gcs = _codec(1, 190)
    _feed(handler, gcs.heartbeat_encode(m.MAV_TYPE_GCS, m.MAV_AUTOPILOT_INVALID, 0, 0, 0).pack(gcs))
    assert handler.heartbeat_stamp() is None
    fc = _codec(1, 1)
    hb = fc.heartbeat_encode(m.MAV_TYPE_GROUND_ROVER, m.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 4)
    _feed(handler, hb.pack(fc), stamp=3.0)
    assert handler.heartbeat_stamp() == 3.0
    assert handler.autopilot_component() == 1
    assert health.snapshot()["foreign_heartbeat"] == 1


def test_messages_of_another_system_are_ignored_and_counted() -> None:
    health = DeviceHealth()
    handler = MavlinkMessageHandler(health, target_system=1)
    other = _codec(system=7)
    _feed(handler, other.attitude_encode(1, 0, 0, 1.0, 0, 0, 0).pack(other))
    assert handler.attitude() is None
    assert health.snapshot()["other_system"] == 1


def test_bad_crc_and_garbage_are_counted_never_raised() -> None:
    health = DeviceHealth()
    handler = MavlinkMessageHandler(health)
    mav = _codec()
    good = mav.attitude_encode(1, 0, 0, 0.25, 0, 0, 0).pack(mav)
    bad = bytearray(good)
    bad[-3] ^= 0x55  # payload byte: the CRC no longer matches
    _feed(handler, bytes(bad))
    assert health.snapshot()["bad_data"] == 1
    assert "invalid MAVLink CRC" in str(health.last_error)
    _feed(handler, b"\x00\x13garbage\xff" + good)
    assert health.snapshot()["bad_data"] >= 2
    att = handler.attitude()
    assert att is not None and att.yaw == pytest.approx(-0.25)  # the stream recovered


def test_out_of_range_and_non_finite_attitude_are_rejected() -> None:
    health = DeviceHealth()
    handler = MavlinkMessageHandler(health)
    mav = _codec()
    _feed(handler, mav.attitude_encode(1, 0, 0, 7.0, 0, 0, 0).pack(mav))
    _feed(handler, mav.attitude_encode(2, math.nan, 0, 0, 0, 0, 0).pack(mav))
    assert handler.attitude() is None
    assert health.snapshot()["invalid_message"] == 2
    assert "ATTITUDE" in str(health.last_error)


def test_command_ack_is_kept_per_command() -> None:
    handler = MavlinkMessageHandler(DeviceHealth())
    m = dialect()
    mav = _codec()
    raw = mav.command_ack_encode(m.MAV_CMD_SET_MESSAGE_INTERVAL, m.MAV_RESULT_ACCEPTED).pack(mav)
    _feed(handler, raw, 4.0)
    ack = handler.ack(m.MAV_CMD_SET_MESSAGE_INTERVAL)
    assert ack is not None and ack.result == m.MAV_RESULT_ACCEPTED and ack.stamp == 4.0


@pytest.mark.parametrize(
    ("angle", "wrapped"),
    [(math.pi, math.pi), (-math.pi, math.pi), (3 * math.pi / 2, -math.pi / 2), (0.1, 0.1)],
)
def test_wrap_angle_is_half_open(angle: float, wrapped: float) -> None:
    assert wrap_angle(angle) == pytest.approx(wrapped)


def test_unknown_imu_message_is_a_clear_error() -> None:
    with pytest.raises(ValueError, match="imu_message 'IMU9' is not one of"):
        MavlinkMessageHandler(DeviceHealth(), imu_message="IMU9")
