"""The VESC CAN protocol (vedderb/bldc ``comm_can.c``), the part an ESC bus needs.

Every frame has a 29-bit extended id ``packet_id << 8 | controller_id`` and a
big-endian payload:

- ``SET_RPM`` (3): int32 ERPM (motor rpm x pole pairs), 4 bytes.
- ``STATUS_1`` (9): int32 ERPM, int16 motor current x10, int16 duty x1000.
- ``STATUS_4`` (16): int16 FET temp x10, int16 motor temp x10, int16 input current
  x10, int16 PID position x50.
- ``STATUS_5`` (27): int32 tachometer, int16 input voltage x10, int16 reserved.

:func:`decode` raises :class:`VescFrameError` whose ``kind`` names the counter a
backend should bump (``not_extended``, ``unknown_command``, ``bad_length``...).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from enum import IntEnum

import can

#: The controller id a VESC treats as "all controllers".
BROADCAST_ID = 255
#: bldc's CAN_PACKET_ID enum runs without gaps from 0 to here (GNSS_ALT_SPEED_HDOP).
LAST_KNOWN_PACKET_ID = 62


class PacketId(IntEnum):
    """The VESC CAN packet ids this module names (the firmware defines 0..62)."""

    SET_DUTY = 0
    SET_CURRENT = 1
    SET_CURRENT_BRAKE = 2
    SET_RPM = 3
    SET_POS = 4
    STATUS_1 = 9
    STATUS_2 = 14
    STATUS_3 = 15
    STATUS_4 = 16
    PING = 17
    PONG = 18
    STATUS_5 = 27
    STATUS_6 = 58


#: Status frames a VESC broadcasts that an ESC bus does not need.
UNUSED_STATUS = frozenset({PacketId.STATUS_2, PacketId.STATUS_3, PacketId.STATUS_6})

_STATUS_1 = struct.Struct(">ihh")
_STATUS_4 = struct.Struct(">hhhh")
_STATUS_5 = struct.Struct(">ihh")
_SET_RPM = struct.Struct(">i")
_INT32 = (-(2**31), 2**31 - 1)
_INT16 = (-(2**15), 2**15 - 1)


class VescFrameError(ValueError):
    """A frame that is not usable VESC traffic; ``kind`` is the health counter name."""

    def __init__(self, kind: str, message: str) -> None:
        super().__init__(message)
        self.kind = kind


@dataclass(frozen=True)
class Status1:
    controller_id: int
    erpm: int
    current_motor: float
    duty: float


@dataclass(frozen=True)
class Status4:
    controller_id: int
    temp_fet_c: float
    temp_motor_c: float
    current_in: float
    pid_pos: float


@dataclass(frozen=True)
class Status5:
    controller_id: int
    tachometer: int
    voltage_in: float


@dataclass(frozen=True)
class SetRpm:
    controller_id: int
    erpm: int


@dataclass(frozen=True)
class OtherPacket:
    """A known VESC packet that carries nothing an ESC bus uses (commands, unused statuses)."""

    controller_id: int
    packet_id: int


Decoded = Status1 | Status4 | Status5 | SetRpm | OtherPacket


def arbitration_id(packet_id: int, controller_id: int) -> int:
    """The 29-bit id of ``packet_id`` to or from ``controller_id``."""
    if not 0 <= controller_id <= 255:
        raise ValueError(f"VESC controller id {controller_id} is not in 0..255")
    if not 0 <= packet_id <= 0x1FFFFF:
        raise ValueError(f"VESC packet id {packet_id} does not fit the 29-bit id")
    return (packet_id << 8) | controller_id


def split_id(arbitration: int) -> tuple[int, int]:
    """``(packet_id, controller_id)`` of a 29-bit id."""
    return arbitration >> 8, arbitration & 0xFF


def _fixed(value: float, scale: float, limits: tuple[int, int], what: str) -> int:
    scaled = round(value * scale)
    lo, hi = limits
    if not lo <= scaled <= hi:
        raise ValueError(f"{what} {value} does not fit the frame field ({lo}..{hi} after x{scale})")
    return scaled


def _frame(packet_id: int, controller_id: int, payload: bytes) -> can.Message:
    return can.Message(
        arbitration_id=arbitration_id(packet_id, controller_id),
        is_extended_id=True,
        data=payload,
    )


def encode_set_rpm(controller_id: int, erpm: float) -> can.Message:
    """``CAN_PACKET_SET_RPM``: the controller holds ``erpm`` electrical rpm."""
    return _frame(PacketId.SET_RPM, controller_id, _SET_RPM.pack(_fixed(erpm, 1, _INT32, "ERPM")))


def encode_status_1(
    controller_id: int, erpm: float, current_motor: float, duty: float
) -> can.Message:
    return _frame(
        PacketId.STATUS_1,
        controller_id,
        _STATUS_1.pack(
            _fixed(erpm, 1, _INT32, "ERPM"),
            _fixed(current_motor, 10, _INT16, "motor current"),
            _fixed(duty, 1000, _INT16, "duty"),
        ),
    )


def encode_status_4(
    controller_id: int, temp_fet_c: float, temp_motor_c: float, current_in: float, pid_pos: float
) -> can.Message:
    return _frame(
        PacketId.STATUS_4,
        controller_id,
        _STATUS_4.pack(
            _fixed(temp_fet_c, 10, _INT16, "FET temperature"),
            _fixed(temp_motor_c, 10, _INT16, "motor temperature"),
            _fixed(current_in, 10, _INT16, "input current"),
            _fixed(pid_pos, 50, _INT16, "PID position"),
        ),
    )


def encode_status_5(controller_id: int, tachometer: int, voltage_in: float) -> can.Message:
    return _frame(
        PacketId.STATUS_5,
        controller_id,
        _STATUS_5.pack(
            _fixed(tachometer, 1, _INT32, "tachometer"),
            _fixed(voltage_in, 10, _INT16, "input voltage"),
            0,
        ),
    )


def _need(msg: can.Message, size: int, name: str) -> bytes:
    data = bytes(msg.data)
    if len(data) != size:
        raise VescFrameError(
            "bad_length",
            f"VESC {name} from controller {msg.arbitration_id & 0xFF} has {len(data)} "
            f"data bytes, expected {size}",
        )
    return data


def decode(msg: can.Message) -> Decoded:
    """Decode one frame or raise :class:`VescFrameError` saying why it is not VESC traffic."""
    if msg.is_error_frame:
        raise VescFrameError("error_frame", "CAN error frame")
    if not msg.is_extended_id:
        raise VescFrameError(
            "not_extended", f"standard id {msg.arbitration_id:#05x}: VESC uses 29-bit ids"
        )
    if msg.is_remote_frame:
        raise VescFrameError("remote_frame", f"remote frame id {msg.arbitration_id:#x}")
    packet_id, controller_id = split_id(msg.arbitration_id)
    if packet_id > LAST_KNOWN_PACKET_ID:
        raise VescFrameError(
            "unknown_command",
            f"id {msg.arbitration_id:#010x}: packet id {packet_id} is not a VESC CAN packet",
        )
    if packet_id == PacketId.STATUS_1:
        erpm, current, duty = _STATUS_1.unpack(_need(msg, 8, "STATUS_1"))
        return Status1(controller_id, erpm, current / 10.0, duty / 1000.0)
    if packet_id == PacketId.STATUS_4:
        fet, motor, current_in, pid = _STATUS_4.unpack(_need(msg, 8, "STATUS_4"))
        return Status4(controller_id, fet / 10.0, motor / 10.0, current_in / 10.0, pid / 50.0)
    if packet_id == PacketId.STATUS_5:
        tacho, voltage, _reserved = _STATUS_5.unpack(_need(msg, 8, "STATUS_5"))
        return Status5(controller_id, tacho, voltage / 10.0)
    if packet_id == PacketId.SET_RPM:
        (erpm,) = _SET_RPM.unpack(_need(msg, 4, "SET_RPM"))
        return SetRpm(controller_id, erpm)
    return OtherPacket(controller_id, packet_id)
