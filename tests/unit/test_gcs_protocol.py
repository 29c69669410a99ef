"""GCS pieces without sockets: mode table, message fields, manual axes, endpoints, keys, config."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from hal.perception import Perception
from hal.types import EscTelemetry, MotionCommand, Pose, WheelCommand
from rover_fw.config import ConfigError, load_config_text
from rover_fw.config.gcs_endpoint import EndpointError, parse_endpoint
from rover_fw.runtime.gcs import messages, modes
from rover_fw.runtime.gcs.manual import (
    ManualControlError,
    ManualInput,
    ManualScale,
    axes_from_motion,
    motion_from_axes,
)
from rover_fw.runtime.gcs.signing import SigningKeyError, key_from_passphrase, load_key
from rover_fw.runtime.gcs.snapshot import REJECT_NAMES, TelemetrySnapshot

STATES = (
    "idle",
    "look_around",
    "navigate",
    "target_lock",
    "trapped",
    "halted",
    "manual",
    "done",
    "failed",
)
SCALE = ManualScale(max_speed_m_s=0.5, max_yaw_rate_rad_s=1.0)


def _roundtrip(msg: mavlink.MAVLink_message) -> mavlink.MAVLink_message:
    buf = msg.pack(mavlink.MAVLink(None, 1, 1))
    (out,) = mavlink.MAVLink(None).parse_buffer(buf)
    return out


def test_every_state_has_its_own_custom_mode_and_ardurover_names_where_they_fit() -> None:
    assert set(modes.CUSTOM_MODE) == set(STATES)
    assert len(set(modes.CUSTOM_MODE.values())) == len(STATES)
    rover = mavutil.mode_mapping_rover
    assert rover[modes.custom_mode("manual")] == "MANUAL"
    assert rover[modes.custom_mode("halted")] == "HOLD"
    assert rover[modes.custom_mode("navigate")] == "AUTO"
    others = set(STATES) - {"manual", "halted", "navigate"}
    assert not {modes.custom_mode(s) for s in others} & rover.keys()  # never a wrong name
    for state in STATES:
        assert modes.state_name(modes.custom_mode(state)) == state
    assert modes.custom_mode("a_new_state") == modes.UNKNOWN_CUSTOM_MODE
    assert modes.state_name(7) == "mode(7)"


def test_base_mode_flags_follow_motion_and_state() -> None:
    f = mavlink
    assert modes.base_mode("idle", False) == f.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    manual = modes.base_mode("manual", True)
    assert manual & f.MAV_MODE_FLAG_SAFETY_ARMED and manual & f.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
    assert not manual & f.MAV_MODE_FLAG_AUTO_ENABLED
    for state in ("look_around", "navigate", "target_lock", "trapped"):
        flags = modes.base_mode(state, False)
        assert flags & f.MAV_MODE_FLAG_AUTO_ENABLED and not flags & f.MAV_MODE_FLAG_SAFETY_ARMED
    assert modes.system_status("navigate", True) == f.MAV_STATE_CRITICAL
    assert modes.system_status("done", False) == f.MAV_STATE_STANDBY


@pytest.mark.parametrize(
    ("custom", "wanted"),
    [(0, modes.GcsMode.MANUAL), (4.0, modes.GcsMode.HOLD), (10, modes.GcsMode.AUTO),
     (1, None), (0.5, None), (math.nan, None), (math.inf, None), (101, None)],
)  # fmt: skip
def test_requested_modes(custom: float, wanted: modes.GcsMode | None) -> None:
    assert modes.requested_mode(custom) == wanted


def test_heartbeat_fields() -> None:
    hb = _roundtrip(messages.heartbeat(TelemetrySnapshot(state="target_lock", moving=True)))
    assert (hb.type, hb.autopilot) == (
        mavlink.MAV_TYPE_GROUND_ROVER,
        mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
    )
    assert hb.custom_mode == 102 and hb.mavlink_version == 3
    assert mavutil.mode_string_v10(hb) == "Mode(102)"  # what MAVProxy prints for it
    for state, name in (("manual", "MANUAL"), ("halted", "HOLD"), ("navigate", "AUTO")):
        hb = _roundtrip(messages.heartbeat(TelemetrySnapshot(state=state)))
        assert mavutil.mode_string_v10(hb) == name


def test_sys_status_without_escs_says_battery_unknown() -> None:
    status = _roundtrip(messages.sys_status(TelemetrySnapshot(health={"camera": True}), 70000))
    assert status.voltage_battery == 65535 and status.current_battery == -1
    assert status.errors_comm == 65535  # saturates instead of wrapping
    bits = mavlink.MAV_SYS_STATUS_SENSOR_VISION_POSITION
    assert status.onboard_control_sensors_present == bits
    assert status.onboard_control_sensors_health == bits


def test_sys_status_skips_lost_wheels_in_the_battery_mean() -> None:
    esc = (
        EscTelemetry(0, 10.0, 12.0, 2.0, 30.0, 0, 0.0),
        None,
        EscTelemetry(2, 10.0, 11.0, 1.5, 30.0, 0, 0.0),
        None,
    )
    status = _roundtrip(messages.sys_status(TelemetrySnapshot(esc=esc), 0))
    assert status.voltage_battery == 11500 and status.current_battery == 350
    assert status.onboard_control_sensors_present & mavlink.MAV_SYS_STATUS_SENSOR_BATTERY


def test_heading_and_throttle_in_vfr_hud() -> None:
    assert messages.heading_deg(0.0) == 0
    assert messages.heading_deg(math.pi / 2) == 270  # CCW quarter turn = heading west
    assert messages.heading_deg(-math.pi / 2) == 90
    assert messages.vfr_hud(TelemetrySnapshot()) is None  # no heading source, no message
    snap = TelemetrySnapshot(
        pose=Pose(yaw=-0.5),
        wheel_command=WheelCommand((0.1, -0.15, 0.0, 0.05)),
    )
    hud = _roundtrip(messages.vfr_hud(snap))
    assert hud.heading == 29 and hud.throttle == 15


def test_tile_score_names_fit_named_value_float() -> None:
    grid = np.zeros((8, 8))
    perception = Perception(grid, grid, grid, grid, stamp=0.0)
    names = [m.name for m in messages.tile_scores(perception, 0)]
    assert len(names) == 3 * 64 and len(set(names)) == len(names)
    assert max(len(n) for n in names) <= 10
    assert {"nav_0_0", "tgt_7_7", "fam_3_5"} <= set(names)
    assert messages.RPM_NAMES == ("rpm_fl", "rpm_fr", "rpm_rl", "rpm_rr")
    with pytest.raises(ValueError, match="longer than 10"):
        messages.named_float(0, "much_too_long", 1.0)


@pytest.mark.parametrize("length", [0, 1, 49, 50, 51, 100, 149])
def test_statustext_chunks_reassemble(length: int) -> None:
    text = "".join(chr(ord("a") + i % 26) for i in range(length))
    msgs = [_roundtrip(m) for m in messages.statustext(text, 6, chunk_id=9)]
    assert "".join(m.text for m in msgs) == text
    if length <= 50:
        assert len(msgs) == 1 and msgs[0].id == 0
    else:
        assert {m.id for m in msgs} == {9} and [m.chunk_seq for m in msgs] == list(range(len(msgs)))
        assert len(msgs[-1].text) < 50  # the receiver knows the text ended


def test_snapshot_rejects_unknown_health_names() -> None:
    with pytest.raises(ValueError, match=r"\['gps'\] unknown; accepted: fc, esc"):
        TelemetrySnapshot(health={"gps": True})
    with pytest.raises(ValueError, match=r"rejects names \['gps'\] unknown; accepted: esc, fc"):
        TelemetrySnapshot(rejects={"gps": 1})


def test_each_driver_reject_count_is_a_named_value_int() -> None:
    snap = TelemetrySnapshot(
        rejects={name: i for i, name in enumerate(REJECT_NAMES)} | {"fc": 2**40}
    )
    values = {m.name: m.value for m in map(_roundtrip, messages.reject_values(snap, 7))}
    assert values == {"rej_esc": 0, "rej_fc": 2**31 - 1, "rej_lidar": 2, "rej_camera": 3}
    assert list(messages.reject_values(TelemetrySnapshot(), 7)) == []  # no drivers, no values
    with pytest.raises(ValueError, match="NAMED_VALUE_INT name 'much_too_long' is longer than 10"):
        messages.named_int(0, "much_too_long", 1)


def test_manual_axes_map_to_body_velocity() -> None:
    cmd = motion_from_axes(1000, 1000, 1000, SCALE, stamp=2.0)
    assert (cmd.vx, cmd.vy, cmd.yaw_rate, cmd.stamp) == (0.5, -0.5, -1.0, 2.0)  # right = -y
    assert motion_from_axes(32767, 32767, 32767, SCALE, 0.0).is_zero()  # INT16_MAX: unused
    assert str(motion_from_axes(0, 0, 0, SCALE, 0.0).vy) == "0.0"  # no negative zero
    with pytest.raises(ManualControlError, match=r"MANUAL_CONTROL.r=-1001 outside"):
        motion_from_axes(0, 0, -1001, SCALE, 0.0)


@given(
    st.integers(-1000, 1000),
    st.integers(-1000, 1000),
    st.integers(-1000, 1000),
)
def test_manual_axes_roundtrip(x: int, y: int, r: int) -> None:
    assert axes_from_motion(motion_from_axes(x, y, r, SCALE, 0.0), SCALE) == (x, y, r)


def test_deadman_zeroes_commands_older_than_the_timeout() -> None:
    held = ManualInput(timeout_s=0.5)
    assert held.command(0.0).is_zero() and not held.expire(10.0)
    cmd = MotionCommand(vx=0.3, stamp=1.0)
    held.accept(cmd, now=1.0)
    assert held.command(1.5) == cmd  # exactly at the timeout still counts as fresh
    assert held.command(1.51).is_zero()
    assert not held.expire(1.4)
    assert held.expire(1.6) and not held.expire(1.7)  # reported once
    held.accept(MotionCommand(), now=2.0)
    assert not held.expire(3.0)  # a stale zero needs no zeroing
    held.accept(cmd, now=4.0)
    held.clear()
    assert held.command(4.1).is_zero()


@pytest.mark.parametrize(
    ("text", "kind", "pymav", "datagram"),
    [
        ("udpout:127.0.0.1:14550", "udpout", "udpout:127.0.0.1:14550", True),
        ("udpin:0.0.0.0:0", "udpin", "udpin:0.0.0.0:0", True),
        ("tcp:localhost:5760", "tcp", "tcp:localhost:5760", False),
        ("serial:/dev/ttyUSB0:57600", "serial", "/dev/ttyUSB0", False),
    ],
)
def test_endpoints_parse(text: str, kind: str, pymav: str, datagram: bool) -> None:
    endpoint = parse_endpoint(text)
    assert (endpoint.kind, endpoint.pymavlink(), endpoint.datagram) == (kind, pymav, datagram)


@pytest.mark.parametrize(
    ("text", "why"),
    [
        ("udp:127.0.0.1:14550", "'udp' is not one of udpin, udpout, tcp, tcpin, serial"),
        ("udpout:127.0.0.1:0", "not a number in 1..65535"),
        ("udpout:127.0.0.1:http", "port 'http'"),
        ("udpout:14550", "missing HOST:PORT"),
        ("serial:/dev/ttyUSB0", "serial needs DEVICE:BAUD"),
        ("14550", "missing ':'"),
    ],
)
def test_bad_endpoints_name_the_problem(text: str, why: str) -> None:
    with pytest.raises(EndpointError, match="expected {udpin") as err:
        parse_endpoint(text)
    assert why in str(err.value)


def test_signing_keys_from_hex_files_and_passphrases(tmp_path) -> None:
    key = key_from_passphrase("secret")
    assert len(key) == 32 and load_key(key.hex()) == key
    (tmp_path / "hex").write_text(key.hex().upper() + "\n")
    (tmp_path / "raw").write_bytes(key)
    assert load_key(str(tmp_path / "hex")) == key == load_key(str(tmp_path / "raw"))
    with pytest.raises(SigningKeyError, match="cannot be read as a key file"):
        load_key(str(tmp_path / "absent"))


def test_gcs_config_errors_name_the_key() -> None:
    with pytest.raises(ConfigError, match="gcs.endpoint.*'udp' is not one of"):
        load_config_text("gcs:\n  endpoint: 'udp:127.0.0.1:14550'\n")
    with pytest.raises(ConfigError, match="gcs.signing_key.*exactly 64 hex digits"):
        load_config_text("gcs:\n  signing_key: 'abcd'\n")
    config = load_config_text("gcs:\n  endpoint: null\n  signing_key: /etc/rover/gcs.key\n")
    assert config.gcs.endpoint is None and config.gcs.signing_key == "/etc/rover/gcs.key"


def test_docs_mode_table_matches_the_code() -> None:
    doc = (Path(__file__).resolve().parents[2] / "docs" / "gcs.md").read_text()
    rows: dict[str, int] = {}
    for line in doc.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if line.startswith("| `") and len(cells) == 5:  # the mode-mapping table
            rows[cells[0].strip("`")] = int(cells[1])
    assert rows == modes.CUSTOM_MODE
