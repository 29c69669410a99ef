"""VESC CAN frames byte for byte as the bldc firmware's comm_can.c builds and reads them."""

from __future__ import annotations

import can
import pytest
from hypothesis import given
from hypothesis import strategies as st

from drivers.esc import vesc_protocol as vp

# (frame built by this module, id, payload worked out by hand from comm_can.c's buffer_append_*)
GOLDEN = [
    (lambda: vp.encode_set_rpm(5, 21000), 0x0305, "00 00 52 08"),
    (lambda: vp.encode_set_rpm(254, -1), 0x03FE, "ff ff ff ff"),
    (lambda: vp.encode_status_1(1, -21000, 12.3, 0.456), 0x0901, "ff ff ad f8 00 7b 01 c8"),
    (lambda: vp.encode_status_4(2, 45.6, 50.1, -3.2, 10.0), 0x1002, "01 c8 01 f5 ff e0 01 f4"),
    (lambda: vp.encode_status_5(3, 123456, 24.3), 0x1B03, "00 01 e2 40 00 f3 00 00"),
]


@pytest.mark.parametrize(("build", "ident", "payload"), GOLDEN)
def test_frames_match_the_firmware_layout(build, ident: int, payload: str) -> None:
    msg = build()
    assert msg.is_extended_id
    assert msg.arbitration_id == ident
    assert bytes(msg.data) == bytes.fromhex(payload)


def _frame(ident: int, payload: str, extended: bool = True) -> can.Message:
    return can.Message(arbitration_id=ident, is_extended_id=extended, data=bytes.fromhex(payload))


def test_decodes_hand_made_status_frames() -> None:
    s1 = vp.decode(_frame(0x0901, "ff ff ad f8 00 7b 01 c8"))
    assert s1 == vp.Status1(controller_id=1, erpm=-21000, current_motor=12.3, duty=0.456)
    s4 = vp.decode(_frame(0x1002, "01 c8 01 f5 ff e0 01 f4"))
    assert s4 == vp.Status4(2, temp_fet_c=45.6, temp_motor_c=50.1, current_in=-3.2, pid_pos=10.0)
    s5 = vp.decode(_frame(0x1B03, "00 01 e2 40 00 f3 00 00"))
    assert s5 == vp.Status5(3, tachometer=123456, voltage_in=24.3)
    assert vp.decode(_frame(0x0305, "00 00 52 08")) == vp.SetRpm(5, 21000)


def test_known_packets_without_use_are_recognised_not_rejected() -> None:
    assert vp.decode(_frame(0x0E07, "00" * 8)) == vp.OtherPacket(7, vp.PacketId.STATUS_2)
    assert vp.decode(_frame(0x0107, "00" * 4)) == vp.OtherPacket(7, vp.PacketId.SET_CURRENT)


@pytest.mark.parametrize(
    ("msg", "kind", "words"),
    [
        (_frame(0x680, "03 22 01 00 00 00 00 00", extended=False), "not_extended", "standard id"),
        (_frame(0x6401, "00" * 8), "unknown_command", "packet id 100"),
        (_frame(0x0901, "00" * 7), "bad_length", "7 data bytes, expected 8"),
        (_frame(0x1001, ""), "bad_length", "0 data bytes"),
        (_frame(0x0301, "00 00 00 00 00"), "bad_length", "SET_RPM"),
        (
            can.Message(arbitration_id=0x0901, is_extended_id=True, is_remote_frame=True, dlc=8),
            "remote_frame",
            "remote",
        ),
        (can.Message(arbitration_id=0x40, is_error_frame=True, dlc=8), "error_frame", "error"),
    ],
)
def test_malformed_frames_name_their_counter(msg: can.Message, kind: str, words: str) -> None:
    with pytest.raises(vp.VescFrameError) as err:
        vp.decode(msg)
    assert err.value.kind == kind
    assert words in str(err.value)


def test_values_outside_the_fields_are_refused_when_encoding() -> None:
    with pytest.raises(ValueError, match="ERPM"):
        vp.encode_set_rpm(1, 2**31)
    with pytest.raises(ValueError, match="motor current"):
        vp.encode_status_1(1, 0, 4000.0, 0.0)
    with pytest.raises(ValueError, match="controller id 256"):
        vp.encode_set_rpm(256, 0)


@given(
    cid=st.integers(0, 254),
    erpm=st.integers(-(2**31), 2**31 - 1),
    current=st.integers(-32768, 32767),
    duty=st.integers(-32768, 32767),
)
def test_status_1_round_trips(cid: int, erpm: int, current: int, duty: int) -> None:
    msg = vp.encode_status_1(cid, erpm, current / 10, duty / 1000)
    assert vp.decode(msg) == vp.Status1(cid, erpm, current / 10, duty / 1000)


@given(cid=st.integers(0, 254), ident_high=st.integers(vp.LAST_KNOWN_PACKET_ID + 1, 0x1FFFFF))
def test_every_id_past_the_firmware_enum_is_unknown(cid: int, ident_high: int) -> None:
    with pytest.raises(vp.VescFrameError) as err:
        vp.decode(_frame((ident_high << 8) | cid, "00" * 8))
    assert err.value.kind == "unknown_command"
