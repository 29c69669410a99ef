"""The GCS endpoint on loopback against a plain pymavlink peer playing the ground station."""

from __future__ import annotations

import socket
from collections.abc import Iterator

import can
import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from support import FakeCamera, FakeFc, FakeLidar, ManualClock, ScriptedPerception, wait_until
from support.gcs import FakeFirmware, Peer

from drivers.esc.can_link import CanLink, bus_opener
from drivers.esc.vesc_bus import VescEscBus
from hal.interfaces import DeviceHealth
from hal.perception import Perception
from hal.types import Attitude, EscTelemetry, Pose
from rover_fw.config.schema import Gcs, RoverConfig
from rover_fw.runtime.devices import DeviceSet
from rover_fw.runtime.firmware import Firmware
from rover_fw.runtime.gcs.link import GcsLink
from rover_fw.runtime.gcs.modes import CUSTOM_MODE, GcsMode
from rover_fw.runtime.gcs.signing import key_from_passphrase
from rover_fw.runtime.gcs.snapshot import TelemetrySnapshot

KEY = key_from_passphrase("rover-fw test key")


@pytest.fixture
def firmware() -> FakeFirmware:
    return FakeFirmware()


def _link(firmware: FakeFirmware, **settings: object) -> GcsLink:
    base = {"endpoint": "udpin:127.0.0.1:0", "heartbeat_rate_hz": 20.0, "telemetry_rate_hz": 20.0}
    base.update(settings)
    return GcsLink(Gcs(**base), firmware.provide, firmware.callbacks()).start()


@pytest.fixture
def rig(firmware: FakeFirmware) -> Iterator[tuple[GcsLink, Peer]]:
    link = _link(firmware)
    peer = Peer(f"udpout:127.0.0.1:{link.local_address()[1]}")
    peer.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    try:
        yield link, peer
    finally:
        peer.close()
        link.close()


def test_heartbeat_is_a_ground_rover_with_the_state_as_custom_mode(rig, firmware) -> None:
    link, peer = rig
    hb = peer.wait("HEARTBEAT")
    assert hb.type == mavlink.MAV_TYPE_GROUND_ROVER
    assert hb.autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
    assert hb.custom_mode == CUSTOM_MODE["idle"]
    assert hb.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert not hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.get_srcSystem() == 1 and hb.get_srcComponent() == 1
    firmware.set(state="navigate", moving=True)
    hb = peer.wait("HEARTBEAT", lambda m: m.custom_mode == CUSTOM_MODE["navigate"])
    assert hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.base_mode & mavlink.MAV_MODE_FLAG_AUTO_ENABLED
    assert hb.system_status == mavlink.MAV_STATE_ACTIVE
    text = peer.wait("STATUSTEXT", lambda m: "navigate" in m.text)
    assert text.text == "state idle -> navigate"
    wait_until(lambda: link.gcs_heartbeat_age() is not None, what="GCS heartbeat noticed")


def test_telemetry_heading_position_battery_rpm_obstacle_scores(rig, firmware) -> None:
    _, peer = rig
    esc = tuple(
        EscTelemetry(i, rpm=100.0 * (i + 1) * (-1) ** i, voltage=12.0 + i, current=1.0,
                     temperature_c=30.0, error_count=0, stamp=0.0)
        for i in range(4)
    )  # fmt: skip
    grid = np.arange(6, dtype=float).reshape(2, 3) / 10
    firmware.set(
        attitude=Attitude(0.0, 0.0, yaw=np.pi / 2, yaw_rate=0.1, stamp=0.0),
        pose=Pose(x=1.0, y=2.0, yaw=np.pi / 2, vx=0.3, vy=0.4),
        esc=esc,
        nearest_obstacle_m=1.25,
        health={"fc": True, "esc": True, "lidar": False},
        perception=Perception(grid, -grid, grid / 2, grid * 100, stamp=1.0, seq=3),
    )
    att = peer.wait("ATTITUDE", lambda m: m.yaw != 0)
    assert att.yaw == pytest.approx(-np.pi / 2)  # NED: clockwise positive
    assert att.yawspeed == pytest.approx(-0.1)
    hud = peer.wait("VFR_HUD")
    assert hud.heading == 270 and hud.groundspeed == pytest.approx(0.5)
    pos = peer.wait("LOCAL_POSITION_NED")
    assert (pos.x, pos.y, pos.vx, pos.vy) == pytest.approx((1.0, -2.0, 0.3, -0.4))
    status = peer.wait("SYS_STATUS", lambda m: m.voltage_battery != 65535)
    assert status.voltage_battery == 13500  # mean of the four ESC voltages, in mV
    lidar_bit = mavlink.MAV_SYS_STATUS_SENSOR_LASER_POSITION
    assert status.onboard_control_sensors_present & lidar_bit
    assert not status.onboard_control_sensors_health & lidar_bit
    assert status.onboard_control_sensors_health & mavlink.MAV_SYS_STATUS_AHRS
    values: dict[str, float] = {}
    wanted = {"rpm_fl", "rpm_rr", "obstacle_m", "nav_1_2", "tgt_0_1", "fam_1_0"}

    def named_values() -> bool:
        while (msg := peer.take("NAMED_VALUE_FLOAT")) is not None:
            values[msg.name] = msg.value
        return wanted <= values.keys()

    wait_until(named_values, what=f"NAMED_VALUE_FLOAT {sorted(wanted)}")
    assert values["rpm_fl"] == 100.0 and values["rpm_rr"] == -400.0
    assert values["obstacle_m"] == 1.25
    assert values["nav_1_2"] == pytest.approx(0.5)
    assert values["tgt_0_1"] == pytest.approx(-0.1)
    assert values["fam_1_0"] == pytest.approx(0.15)


def test_modes_switch_by_set_mode_and_do_set_mode_with_acks(rig, firmware) -> None:
    link, peer = rig
    peer.wait("HEARTBEAT")
    flag = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    peer.mav.command_long_send(1, 1, mavlink.MAV_CMD_DO_SET_MODE, 0, flag, 0, 0, 0, 0, 0, 0)
    ack = peer.wait("COMMAND_ACK")
    assert ack.command == mavlink.MAV_CMD_DO_SET_MODE
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    assert ack.target_system == 255
    peer.wait("HEARTBEAT", lambda m: m.custom_mode == CUSTOM_MODE["manual"])
    peer.mav.set_mode_send(1, flag, CUSTOM_MODE["halted"])
    ack = peer.wait("COMMAND_ACK")
    assert (ack.command, ack.result) == (mavlink.MAVLINK_MSG_ID_SET_MODE, 0)
    firmware.refuse_auto = True
    peer.mav.set_mode_send(1, flag, 10)
    assert peer.wait("COMMAND_ACK").result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED
    peer.mav.set_mode_send(1, flag, 7)  # ArduRover SIMPLE: not a mode we offer
    assert peer.wait("COMMAND_ACK").result == mavlink.MAV_RESULT_DENIED
    peer.mav.command_long_send(1, 1, mavlink.MAV_CMD_DO_SET_MODE, 0, 0, 0, 0, 0, 0, 0, 0)
    assert peer.wait("COMMAND_ACK").result == mavlink.MAV_RESULT_DENIED  # no custom-mode flag
    peer.mav.command_long_send(1, 1, mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0, 0)
    assert peer.wait("COMMAND_ACK").result == mavlink.MAV_RESULT_UNSUPPORTED
    assert firmware.modes == [GcsMode.MANUAL, GcsMode.HOLD, GcsMode.AUTO]
    counts = link.health.snapshot()
    assert counts["mode_accepted"] == 2 and counts["mode_refused"] == 3


def test_manual_control_only_in_manual_mode_and_deadman(rig, firmware) -> None:
    link, peer = rig
    peer.wait("HEARTBEAT")
    peer.mav.manual_control_send(1, 1000, 0, 32767, 0, 0)
    wait_until(lambda: link.health.snapshot().get("manual_refused") == 1, what="refusal counted")
    peer.wait("STATUSTEXT", lambda m: "not manual" in m.text)
    assert firmware.commands == [] and link.manual_command().is_zero()

    firmware.set(state="manual")
    peer.mav.manual_control_send(1, 1000, -500, 32767, 250, 0)
    wait_until(lambda: len(firmware.commands) == 1, what="manual command delivered")
    cmd = firmware.commands[0]
    assert (cmd.vx, cmd.vy, cmd.yaw_rate) == pytest.approx((0.5, 0.25, -0.25))
    assert link.manual_command(cmd.stamp + 0.1) == cmd
    assert link.manual_command(cmd.stamp + 0.6).is_zero()  # older than 0.5 s reads zero
    wait_until(lambda: len(firmware.commands) == 2, what="deadman pushes a zero")
    assert firmware.commands[1].is_zero()
    assert link.health.snapshot()["manual_timeout"] == 1

    peer.mav.manual_control_send(1, 2000, 0, 0, 0, 0)  # out of range: refused, counted
    peer.mav.manual_control_send(2, 500, 0, 0, 0, 0)  # another system's
    wait_until(lambda: link.health.snapshot().get("other_target") == 1, what="other target counted")
    wait_until(lambda: link.health.snapshot().get("manual_out_of_range") == 1, what="range counted")
    assert len(firmware.commands) == 2


def test_estop_by_disarm_zeroes_and_acks(rig, firmware) -> None:
    link, peer = rig
    peer.wait("HEARTBEAT")
    firmware.set(state="manual", moving=True)
    peer.mav.manual_control_send(1, 800, 0, 32767, 0, 0)
    wait_until(lambda: len(firmware.commands) == 1, what="manual command delivered")
    peer.mav.command_long_send(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 0, 0, 0, 0, 0, 0)
    ack = peer.wait("COMMAND_ACK")
    assert (ack.command, ack.result) == (mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0)
    assert firmware.estops == 1
    assert firmware.commands[-1].is_zero() and link.manual_command().is_zero()
    peer.wait("STATUSTEXT", lambda m: "E-STOP" in m.text)
    peer.wait("HEARTBEAT", lambda m: m.custom_mode == CUSTOM_MODE["halted"])
    peer.mav.command_long_send(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
    assert peer.wait("COMMAND_ACK").result == mavlink.MAV_RESULT_DENIED  # arming is not a thing


def test_garbage_is_counted_and_the_link_keeps_working(rig, firmware) -> None:
    link, peer = rig
    peer.wait("HEARTBEAT")
    port = link.local_address()[1]
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as raw:
        good = mavlink.MAVLink_set_mode_message(1, 1, 0).pack(mavlink.MAVLink(None, 255, 190))
        for junk in (
            b"\x00\x01garbage",
            b"\xfd\xff\x00",  # header promising 255 bytes, then nothing
            good[:-3] + b"\x00\x00\x00",  # bad CRC
            bytes(range(256)) * 3,
            b"",
            good[:5],
        ):
            raw.sendto(junk, ("127.0.0.1", port))
    wait_until(lambda: link.health.snapshot().get("truncated", 0) >= 2, what="truncations counted")
    wait_until(lambda: link.health.snapshot().get("malformed", 0) >= 2, what="garbage counted")
    peer.mav.set_mode_send(1, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 0)
    assert peer.wait("COMMAND_ACK").result == mavlink.MAV_RESULT_ACCEPTED
    assert firmware.snapshot.state == "manual"
    peer.wait("SYS_STATUS", lambda m: m.errors_comm >= 4)


def test_a_frame_a_driver_rejects_reaches_the_ground_station() -> None:
    """The real VESC driver counts a malformed CAN frame; a ground station sees rej_esc move."""
    config = RoverConfig.model_validate(
        {"gcs": {"endpoint": "udpin:127.0.0.1:0", "telemetry_rate_hz": 20.0}}
    )
    clock = ManualClock(100.0)
    channel = "gcs-rejects"
    esc = VescEscBus(
        CanLink(bus_opener("virtual", channel), DeviceHealth()), config.esc, config.geometry
    )
    wire = can.Bus(interface="virtual", channel=channel)
    devices = DeviceSet(clock, esc, FakeFc(clock), FakeCamera(), FakeLidar(clock))
    fw = Firmware(config, devices, ScriptedPerception(), target="nothing")
    assert fw.gcs is not None
    fw.gcs.start()
    peer = Peer(f"udpout:127.0.0.1:{fw.gcs.local_address()[1]}")
    peer.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)

    def rejects(name: str, value: int) -> mavlink.MAVLink_message:
        return peer.wait("NAMED_VALUE_INT", lambda m: m.name == name and m.value == value)

    try:
        for name in ("rej_esc", "rej_fc", "rej_lidar", "rej_camera"):
            rejects(name, 0)
        wire.send(can.Message(arbitration_id=0x123, is_extended_id=False, data=b"\x01"))
        rejects("rej_esc", 1)
        assert esc.health.snapshot().get("not_extended") == 1  # the driver's own counter
    finally:
        peer.close()
        fw.gcs.close()
        wire.shutdown()
        devices.close()


def test_supervisor_trip_and_provider_faults(rig, firmware) -> None:
    link, peer = rig
    peer.wait("HEARTBEAT")
    firmware.set(halt_reason="lidar: obstacle 0.21 m ahead")
    msg = peer.wait("STATUSTEXT", lambda m: m.text.startswith("halt"))
    assert msg.text == "halt: lidar: obstacle 0.21 m ahead"
    assert msg.severity == mavlink.MAV_SEVERITY_WARNING
    peer.wait("HEARTBEAT", lambda m: m.system_status == mavlink.MAV_STATE_CRITICAL)
    firmware.set(halt_reason=None)
    peer.wait("STATUSTEXT", lambda m: m.text == "halt cleared")
    link.post_statustext("x" * 120)
    chunks = [peer.wait("STATUSTEXT", lambda m: m.id != 0) for _ in range(3)]
    assert [c.chunk_seq for c in chunks] == [0, 1, 2]
    assert "".join(c.text for c in chunks) == "x" * 120

    def broken() -> TelemetrySnapshot:
        raise RuntimeError("odometry not ready")

    link._telemetry = broken  # the provider failing must not stop the link
    wait_until(lambda: link.health.snapshot().get("telemetry_error", 0) >= 2, what="faults counted")
    assert "odometry not ready" in (link.health.last_error or "")
    link._telemetry = firmware.provide
    peer.wait("HEARTBEAT")


def test_udpout_endpoint_reaches_a_listening_ground_station(firmware) -> None:
    peer = Peer("udpin:127.0.0.1:0")
    port = peer.conn.port.getsockname()[1]
    link = _link(firmware, endpoint=f"udpout:127.0.0.1:{port}")
    try:
        assert peer.wait("HEARTBEAT").type == mavlink.MAV_TYPE_GROUND_ROVER
        peer.mav.set_mode_send(1, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 0)  # reply path
        assert peer.wait("COMMAND_ACK").result == mavlink.MAV_RESULT_ACCEPTED
    finally:
        link.close()
        peer.close()


def test_signing_rejects_unsigned_and_wrongly_signed_commands(firmware) -> None:
    link = _link(firmware, signing_key=KEY.hex(), link_id=3)
    port = link.local_address()[1]
    good = Peer(f"udpout:127.0.0.1:{port}", key=KEY)
    unsigned = Peer(f"udpout:127.0.0.1:{port}", system_id=254)
    wrong = Peer(f"udpout:127.0.0.1:{port}", key=key_from_passphrase("guess"), system_id=253)
    flag = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    try:
        assert link.signed
        for peer in (good, unsigned, wrong):
            peer.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        hb = good.wait("HEARTBEAT")
        assert hb.get_signed() and hb.get_link_id() == 3
        unsigned.mav.set_mode_send(1, flag, 0)
        wrong.mav.set_mode_send(1, flag, 0)
        wait_until(lambda: link.health.snapshot().get("unsigned_rejected", 0) >= 2, what="unsigned")
        wait_until(
            lambda: link.health.snapshot().get("bad_signature", 0) >= 2, what="bad signatures"
        )
        assert firmware.modes == []
        good.mav.set_mode_send(1, flag, 0)
        ack = good.wait("COMMAND_ACK")
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED and ack.get_signed()
        assert firmware.modes == [GcsMode.MANUAL]
    finally:
        for peer in (good, unsigned, wrong):
            peer.close()
        link.close()


def test_disabled_endpoint_and_bad_key_file_are_clear_errors(firmware, tmp_path) -> None:
    with pytest.raises(ValueError, match="gcs.endpoint is null"):
        GcsLink(Gcs(endpoint=None), firmware.provide, firmware.callbacks())
    key_file = tmp_path / "key.bin"
    key_file.write_bytes(b"short")
    with pytest.raises(ValueError, match="expected 64 hex digits or 32 raw bytes, got 5"):
        GcsLink(Gcs(signing_key=str(key_file)), firmware.provide, firmware.callbacks())
