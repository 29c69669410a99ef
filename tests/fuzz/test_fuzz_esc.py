"""CAN frames into both ESC backends: nothing escapes the I/O step, every frame is accounted.

Each example builds a fresh bus on its own python-can ``virtual`` channel, puts the
frames on the wire from a second bus and runs the backend's receive step
(``_service``, what its I/O thread calls) by hand, with the thread never started.
Inputs: random frames of every shape (standard, extended, remote, FD, 0..64 bytes),
DroneCAN ``esc.Status`` transfers with any field values, damaged (bits flipped, frames
lost, repeated or reordered), and VESC frames biased to the status packets and the
configured controller ids.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import can
import dronecan
import pytest
from dronecan import transport
from hypothesis import given
from hypothesis import strategies as st
from support.fuzzing import FUZZ

from drivers.esc import vesc_protocol as vp
from drivers.esc.can_esc_bus import CanEscBus
from drivers.esc.can_link import CanLink, bus_opener
from drivers.esc.dronecan_bus import DroneCanEscBus
from drivers.esc.dronecan_link import MAX_ACTIVE_TRANSFERS
from drivers.esc.vesc_bus import VescEscBus
from hal.interfaces import DeviceHealth
from hal.settings import DeviceSettings

pytestmark = pytest.mark.fuzz

SETTINGS = DeviceSettings()
ESC = SETTINGS.esc
#: Every outcome a DroneCAN frame may have besides telemetry: the rejects, plus valid
#: traffic of other types (``other_transfer``).
DRONECAN_OUTCOMES = (
    "foreign_frame",
    "bad_frame",
    "orphan_frame",
    "bad_transfer",
    "incomplete_transfer",
    "unknown_esc_index",
    "other_transfer",
)
_channels = itertools.count()


class QuietDroneCan(DroneCanEscBus):
    """The DroneCAN backend with its I/O thread left unstarted: the test drives it."""

    def _start(self) -> None:
        """Not started: the test calls ``_service`` itself."""


class QuietVesc(VescEscBus):
    """The VESC backend with its I/O thread left unstarted: the test drives it."""

    def _start(self) -> None:
        """Not started: the test calls ``_service`` itself."""


@contextmanager
def wired(bus_type: type[CanEscBus]) -> Iterator[tuple[Any, can.BusABC]]:
    """A fresh backend and the bus the test sends on, alone on a new virtual channel."""
    channel = f"fuzz-esc-{next(_channels)}"
    bus = bus_type(CanLink(bus_opener("virtual", channel), DeviceHealth()), ESC, SETTINGS.geometry)
    wire = can.Bus(interface="virtual", channel=channel)
    try:
        yield bus, wire
    finally:
        wire.shutdown()
        bus.close()


def feed(bus: CanEscBus, wire: can.BusABC, frames: list[can.Message]) -> dict[str, int]:
    """Send ``frames``, run the receive step until they are taken; the counters' change."""
    before = bus.health.snapshot()
    for frame in frames:
        wire.send(frame)
    for _ in range(len(frames) + 1):  # each step takes at most its budget; bounded
        bus._service(time.monotonic())
    after = bus.health.snapshot()
    assert "io_error" not in after, bus.health.last_error
    return {k: v - before.get(k, 0) for k, v in after.items() if v != before.get(k, 0)}


raw_frames = st.builds(
    lambda extended, ident, data, remote, fd: can.Message(
        arbitration_id=ident if extended else ident & 0x7FF,
        is_extended_id=extended,
        data=data if fd else data[:8],
        is_remote_frame=remote and not fd,
        is_fd=fd,
    ),
    st.booleans(),
    st.integers(0, 0x1FFFFFFF),
    st.binary(max_size=64),
    st.booleans(),
    st.booleans(),
)
status_messages = st.builds(
    lambda index, rpm, volts, amps, temp, errors, power: dronecan.uavcan.equipment.esc.Status(
        esc_index=index,
        rpm=rpm,
        voltage=volts,
        current=amps,
        temperature=temp,
        error_count=errors,
        power_rating_pct=power,
    ),
    st.one_of(st.sampled_from(ESC.wheel_ids), st.integers(0, 31)),
    st.integers(-(2**17), 2**17 - 1),
    st.floats(width=16),
    st.floats(width=16),
    st.floats(0, 600, width=16),
    st.integers(0, 2**32 - 1),
    st.integers(0, 127),
)


def transfer_frames(message: Any, node: int, transfer_id: int) -> list[can.Message]:
    """The CAN frames of one broadcast ``message`` from ``node``, as dronecan sends them."""
    transfer = transport.Transfer(
        payload=message, source_node_id=node, transfer_id=transfer_id, transfer_priority=16
    )
    return [
        can.Message(arbitration_id=f.message_id, is_extended_id=True, data=bytes(f.bytes))
        for f in transfer.to_frames()
    ]


@st.composite
def damaged(draw: st.DrawFn, frames: list[can.Message]) -> list[can.Message]:
    """``frames`` with bits flipped, frames lost, repeated or out of order."""
    out = [
        can.Message(arbitration_id=f.arbitration_id, is_extended_id=True, data=f.data)
        for f in frames
    ]
    for _ in range(draw(st.integers(1, 3))):
        i = draw(st.integers(0, len(out) - 1))
        edit = draw(st.sampled_from(("flip", "id", "drop", "repeat", "swap")))
        if edit == "flip" and out[i].data:
            data = bytearray(out[i].data)
            data[draw(st.integers(0, len(data) - 1))] ^= 1 << draw(st.integers(0, 7))
            out[i].data = data
        elif edit == "id":
            out[i].arbitration_id ^= 1 << draw(st.integers(0, 28))
        elif edit == "drop" and len(out) > 1:
            del out[i]
        elif edit == "repeat":
            out.insert(i, out[i])
        elif edit == "swap" and len(out) > 1:
            out[i], out[-1] = out[-1], out[i]
    return out


@FUZZ
@given(st.lists(raw_frames, min_size=1, max_size=8))
def test_dronecan_random_frames_are_all_accounted(frames: list[can.Message]) -> None:
    with wired(QuietDroneCan) as (bus, wire):
        for msg in frames:
            delta = feed(bus, wire, [msg])
            assert delta.get("rx_frames") == 1
            handled = sum(delta.get(k, 0) for k in (*DRONECAN_OUTCOMES, "telemetry"))
            waiting = msg.data and (msg.arbitration_id, msg.data[-1] & 0x1F) in (
                bus.transfers.active_transfers
            )
            assert handled > 0 or waiting, (msg, delta)  # else: in an unfinished transfer
        assert len(bus.transfers.active_transfers) <= MAX_ACTIVE_TRANSFERS


@FUZZ
@given(status_messages, st.integers(1, 127), st.integers(0, 31), st.data())
def test_dronecan_status_transfers_decode_or_are_counted(
    message: Any, node: int, transfer_id: int, data: st.DataObject
) -> None:
    frames = transfer_frames(message, node, transfer_id)
    wheel = dict(zip(ESC.wheel_ids, range(4), strict=True)).get(int(message.esc_index))
    with wired(QuietDroneCan) as (bus, wire):
        delta = feed(bus, wire, frames)
        if wheel is None:
            assert delta.get("unknown_esc_index") == 1
        else:
            telemetry = bus.telemetry()[wheel]
            assert delta.get("telemetry") == 1 and telemetry is not None
            assert telemetry.rpm == message.rpm * ESC.wheel_direction[wheel]
            assert telemetry.error_count == message.error_count
        broken = data.draw(damaged(frames))
        delta = feed(bus, wire, broken)
        opened = len(bus.transfers.active_transfers)
        handled = sum(delta.get(k, 0) for k in (*DRONECAN_OUTCOMES, "telemetry"))
        assert handled > 0 or opened > 0, delta


def test_dronecan_unfinished_transfers_are_bounded_and_counted() -> None:
    # start frames that never end, each its own transfer: dronecan alone keeps them all
    starts = [
        can.Message(arbitration_id=(n << 8) | 20, is_extended_id=True, data=b"\x00" * 7 + b"\x80")
        for n in range(3 * MAX_ACTIVE_TRANSFERS)
    ]
    with wired(QuietDroneCan) as (bus, wire):
        delta = feed(bus, wire, starts)
        assert len(bus.transfers.active_transfers) == MAX_ACTIVE_TRANSFERS
        assert delta.get("incomplete_transfer") == 2 * MAX_ACTIVE_TRANSFERS
        tail = can.Message(arbitration_id=0x7777, is_extended_id=True, data=b"\x00\x40")
        assert feed(bus, wire, [tail]).get("orphan_frame") == 1  # continues no transfer


vesc_ids = st.one_of(
    st.builds(
        vp.arbitration_id,
        st.sampled_from([*vp.PacketId, vp.LAST_KNOWN_PACKET_ID + 1, 0x1FFFFF]),
        st.sampled_from([*ESC.wheel_ids, 0, 254, 255]),
    ),
    st.integers(0, 0x1FFFFFFF),
)
vesc_frames = st.builds(
    lambda ident, extended, data, remote: can.Message(
        arbitration_id=ident if extended else ident & 0x7FF,
        is_extended_id=extended,
        data=data,
        is_remote_frame=remote,
    ),
    vesc_ids,
    st.sampled_from([True, True, True, False]),  # mostly 29-bit ids: VESC's
    st.binary(max_size=8),
    st.sampled_from([False, False, False, True]),
)


def vesc_expected(msg: can.Message) -> str | None:
    """The one counter the frame should move, by the protocol module's own verdict."""
    try:
        packet = vp.decode(msg)
    except vp.VescFrameError as exc:
        return exc.kind
    if isinstance(packet, vp.OtherPacket | vp.SetRpm):
        return "vesc_other"
    if packet.controller_id not in ESC.wheel_ids:
        return "unknown_controller"
    return "telemetry" if isinstance(packet, vp.Status1) else None


@FUZZ
@given(st.lists(vesc_frames, min_size=1, max_size=8))
def test_vesc_frames_each_move_exactly_their_counter(frames: list[can.Message]) -> None:
    with wired(QuietVesc) as (bus, wire):
        for msg in frames:
            delta = feed(bus, wire, [msg])
            expected = vesc_expected(msg)
            assert delta.pop("rx_frames") == 1
            assert delta == ({} if expected is None else {expected: 1}), (msg, delta)
            if expected == "telemetry":
                wheel = ESC.wheel_ids.index(msg.arbitration_id & 0xFF)
                erpm = vp.decode(msg).erpm
                telemetry = bus.telemetry()[wheel]
                assert telemetry is not None and math.isfinite(telemetry.rpm)
                assert telemetry.rpm == erpm / ESC.vesc_pole_pairs * ESC.wheel_direction[wheel]
