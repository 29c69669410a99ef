"""Real flight logs through the live FC message handler, checked against independent values.

The .tlog (ArduPlane QuadPlane) and the DataFlash .BIN (ArduPlane on a Pixracer) are
opened by pymavlink and fed to the same handler the live link uses. Checks: every
ATTITUDE/ATT becomes a HAL attitude equal to pymavlink's own decode under our sign
convention; the heading agrees with an independently computed one (VFR_HUD heading,
the secondary AHRS ``AHR2``); the yaw rate integrates to the yaw change; IMU axes
and units give gravity on +z.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from drivers.fc.log_replay import replay_log
from drivers.fc.mavlink2 import mavutil

TLOG = "mavlink/uavlogviewer_vtol.tlog"
BIN = "mavlink/pymavlink_test_arduplane_pixracer.BIN"


def _count_independently(path: Path, kind: str) -> int:
    """Messages of ``kind`` in the file, counted by pymavlink alone (no handler)."""
    conn = mavutil.mavlink_connection(str(path))
    n = 0
    while (msg := conn.recv_msg()) is not None:
        n += msg.get_type() == kind
    conn.close()
    return n


def _angle_deg(a: float, b: float) -> float:
    return abs(math.degrees(math.remainder(a - b, 2 * math.pi)))


@pytest.fixture(scope="module")
def tlog(shared_data: Path) -> dict:
    path = shared_data / TLOG
    out: dict = {"path": path, "att": [], "hud": [], "imu_vs_rate": []}
    for msg, handler in replay_log(path):
        kind = msg.get_type()
        if kind == "ATTITUDE":
            out["att"].append((handler.attitude(), msg))
        elif kind == "VFR_HUD":
            out["hud"].append((msg._timestamp, msg.heading))
        elif kind == "RAW_IMU" and handler.attitude() is not None:
            out["imu_vs_rate"].append((handler.imu(), handler.attitude()))
    out["health"] = handler.health.snapshot()
    return out


def test_tlog_every_attitude_is_decoded(tlog: dict) -> None:
    assert len(tlog["att"]) == _count_independently(tlog["path"], "ATTITUDE") == 888
    assert tlog["health"].get("invalid_message", 0) == 0
    assert tlog["health"]["attitude"] == 888


def test_tlog_attitude_matches_pymavlink_decode_in_our_convention(tlog: dict) -> None:
    for att, msg in tlog["att"]:
        assert att.roll == pytest.approx(msg.roll)
        assert att.pitch == pytest.approx(-msg.pitch)
        assert _angle_deg(att.yaw, -msg.yaw) < 1e-6
        assert att.yaw_rate == pytest.approx(-msg.yawspeed)
        assert -math.pi < att.yaw <= math.pi


def test_tlog_heading_agrees_with_vfr_hud(tlog: dict) -> None:
    hud_t = np.array([t for t, _ in tlog["hud"]])
    hud_deg = np.array([h for _, h in tlog["hud"]], dtype=float)
    errors = []
    for att, _msg in tlog["att"]:
        i = min(int(np.searchsorted(hud_t, att.stamp)), len(hud_t) - 1)
        compass = math.radians(hud_deg[i])  # degrees clockwise from north
        errors.append(_angle_deg(att.yaw, -compass))
    assert np.percentile(errors, 50) < 1.0
    assert np.percentile(errors, 99) < 3.0  # integer degrees and message interleaving


def test_tlog_yaw_rate_integrates_to_the_yaw_change(tlog: dict) -> None:
    yaw = np.unwrap([a.yaw for a, _ in tlog["att"]])
    rate = np.array([a.yaw_rate for a, _ in tlog["att"]])
    boot = np.array([m.time_boot_ms for _, m in tlog["att"]]) / 1000.0  # FC clock, not log time
    integrated = np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * np.diff(boot))])
    window = 8
    dyaw = yaw[window:] - yaw[:-window]
    dint = integrated[window:] - integrated[:-window]
    assert np.corrcoef(dyaw, dint)[0, 1] > 0.95
    assert np.median(np.abs(dyaw - dint)) < 0.05


def test_tlog_imu_axes_give_gravity_up_and_gyro_z_equal_to_yaw_rate(tlog: dict) -> None:
    accel_z = np.array([imu.accel[2] for imu, _ in tlog["imu_vs_rate"]])
    assert 8.0 < np.median(accel_z) < 11.5
    gyro_z = np.array([imu.gyro[2] for imu, _ in tlog["imu_vs_rate"]])
    yaw_rate = np.array([att.yaw_rate for _, att in tlog["imu_vs_rate"]])
    assert np.corrcoef(gyro_z, yaw_rate)[0, 1] > 0.9


@pytest.fixture(scope="module")
def dataflash(shared_data: Path) -> dict:
    path = shared_data / BIN
    out: dict = {"path": path, "att": [], "ahr2": [], "imu": []}
    for msg, handler in replay_log(path):
        kind = msg.get_type()
        if kind == "ATT":
            out["att"].append((handler.attitude(), msg))
        elif kind == "AHR2":
            out["ahr2"].append((msg._timestamp, msg.Yaw))
        elif kind == "IMU":
            out["imu"].append(handler.imu())
    out["health"] = handler.health.snapshot()
    return out


def test_dataflash_every_att_is_decoded(dataflash: dict) -> None:
    assert len(dataflash["att"]) == _count_independently(dataflash["path"], "ATT") == 24
    assert dataflash["health"].get("invalid_message", 0) == 0


def test_dataflash_attitude_matches_the_logged_degrees(dataflash: dict) -> None:
    for att, msg in dataflash["att"]:
        assert math.degrees(att.roll) == pytest.approx(msg.Roll)
        assert math.degrees(att.pitch) == pytest.approx(-msg.Pitch)
        assert _angle_deg(att.yaw, -math.radians(msg.Yaw)) < 1e-6
        assert math.isfinite(att.yaw_rate)  # from the DataFlash IMU gyro


def test_dataflash_heading_agrees_with_the_secondary_ahrs(dataflash: dict) -> None:
    t = np.array([s for s, _ in dataflash["ahr2"]])
    yaw2 = np.array([y for _, y in dataflash["ahr2"]])
    for att, _msg in dataflash["att"]:
        i = min(int(np.searchsorted(t, att.stamp)), len(t) - 1)
        assert _angle_deg(att.yaw, -math.radians(yaw2[i])) < 2.0


def test_dataflash_imu_is_gravity_on_plus_z(dataflash: dict) -> None:
    norms = [math.dist((0, 0, 0), imu.accel) for imu in dataflash["imu"]]
    assert np.median(norms) == pytest.approx(9.8, abs=1.0)
    assert np.median([imu.accel[2] for imu in dataflash["imu"]]) > 8.0


def test_missing_log_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="does not exist"):
        next(replay_log(tmp_path / "nope.tlog"))
