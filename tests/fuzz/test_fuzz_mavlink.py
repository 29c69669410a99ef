"""MAVLink byte streams into the FC driver and into the ground-station link.

FC: datagrams on loopback into the driver's own connection, drained by the step its
worker thread runs (``_drain``; the thread is stopped so the test owns the socket).
GCS: datagrams handed to a link that is never started (``support.gcs.deliver``).
Inputs: random bytes, packed messages with any field values (NaN, inf, out of range),
MAVLink 1 and 2, other system ids, and those packets damaged byte by byte.
"""

from __future__ import annotations

import math
import socket
from collections.abc import Iterator

import pytest
from hypothesis import given
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from support.fuzzing import FUZZ, mutated
from support.gcs import FakeFirmware, Signer, deliver

from drivers.fc.mavlink_fc import MavlinkFlightController
from hal.settings import Fc
from rover_fw.config.schema import Gcs
from rover_fw.runtime.gcs.link import GcsLink
from rover_fw.runtime.gcs.signing import key_from_passphrase

pytestmark = pytest.mark.fuzz

floats = st.floats(allow_nan=True, allow_infinity=True, width=32)
int16 = st.integers(-32768, 32767)
u8 = st.integers(0, 255)
KEY = key_from_passphrase("rover-fw fuzz key")

fc_messages = st.one_of(
    st.builds(mavlink.MAVLink_attitude_message, st.integers(0, 2**32 - 1), *[floats] * 6),
    st.builds(
        mavlink.MAVLink_heartbeat_message, u8, u8, u8, st.integers(0, 2**32 - 1), u8, st.just(3)
    ),
    st.builds(mavlink.MAVLink_raw_imu_message, st.integers(0, 2**64 - 1), *[int16] * 9),
    st.builds(mavlink.MAVLink_command_ack_message, st.integers(0, 65535), u8, u8, *[u8] * 3),
)


@st.composite
def packets(draw: st.DrawFn, messages: st.SearchStrategy[mavlink.MAVLink_message]) -> bytes:
    """One packed message from a random sender, MAVLink 1 or 2, maybe damaged."""
    sender = mavlink.MAVLink(None, draw(st.sampled_from([1, 1, 255, 7])), draw(u8))
    sender.seq = draw(u8)
    packet = bytes(draw(messages).pack(sender, force_mavlink1=draw(st.booleans())))
    return draw(st.just(packet) | mutated(st.just(packet)).filter(bool))


def datagrams(messages: st.SearchStrategy[mavlink.MAVLink_message]) -> st.SearchStrategy:
    return st.lists(st.binary(min_size=1, max_size=300) | packets(messages), min_size=1, max_size=4)


@pytest.fixture(scope="module")
def fc() -> Iterator[MavlinkFlightController]:
    """The FC driver on loopback with its worker stopped: the test drains its socket."""
    driver = MavlinkFlightController({"transport": "udpin", "host": "127.0.0.1", "port": 0}, Fc())
    driver._stop.set()
    driver._thread.join()
    yield driver
    driver._close_connection()


def _finite_attitude_and_imu(fc: MavlinkFlightController) -> None:
    att, imu = fc.attitude(), fc.imu()
    if att is not None:
        values = (att.roll, att.pitch, att.yaw, att.yaw_rate)
        assert all(math.isfinite(v) for v in values), att
        assert -math.pi < att.yaw <= math.pi and max(abs(att.roll), abs(att.pitch)) <= 3.2
    if imu is not None:
        assert all(math.isfinite(v) for v in (*imu.accel, *imu.gyro)), imu


def _send_and_drain(fc: MavlinkFlightController, data: list[bytes]) -> dict[str, int]:
    """Put ``data`` on the wire, drain until nothing changes; the counters' change."""
    address = fc._conn.port.getsockname()
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as wire:
        for datagram in data:
            wire.sendto(datagram, address)
    before = seen = fc.health.snapshot()
    for _ in range(100):  # until a drain changes nothing; bounded
        fc._drain()
        now = fc.health.snapshot()
        if now == seen:
            break
        seen = now
    assert "link_error" not in seen, fc.health.last_error
    return {k: v - before.get(k, 0) for k, v in seen.items()}


@FUZZ
@given(datagrams(fc_messages))
def test_fc_driver_takes_any_byte_stream(fc: MavlinkFlightController, data: list[bytes]) -> None:
    delta = _send_and_drain(fc, data)
    # a stream, not datagrams: bytes may wait in the parser for the rest of a packet
    parser = fc._conn.mav
    assert delta.get("messages", 0) + delta.get("bad_data", 0) > 0 or parser.buf_len() > 0
    _finite_attitude_and_imu(fc)
    for _ in range(10):  # what waits is settled by the bytes after it: none waits for ever
        if parser.buf_len() == 0:
            break
        _send_and_drain(fc, [bytes(300)])
    assert parser.buf_len() == 0


@pytest.fixture(scope="module")
def link() -> Iterator[GcsLink]:
    """A link that is never started: the test calls its receive path directly."""
    firmware = FakeFirmware()
    firmware.set(state="manual")
    gcs = GcsLink(Gcs(endpoint="udpin:127.0.0.1:0"), firmware.provide, firmware.callbacks())
    yield gcs
    gcs.close()


@pytest.fixture(scope="module")
def signed_link() -> Iterator[GcsLink]:
    firmware = FakeFirmware()
    firmware.set(state="manual")
    gcs = GcsLink(
        Gcs(endpoint="udpin:127.0.0.1:0", signing_key=KEY.hex()),
        firmware.provide,
        firmware.callbacks(),
    )
    yield gcs
    gcs.close()


gcs_messages = st.one_of(
    st.builds(mavlink.MAVLink_manual_control_message, u8, int16, int16, int16, int16,
              st.integers(0, 65535)),
    st.builds(mavlink.MAVLink_set_mode_message, u8, u8, st.integers(0, 2**32 - 1)),
    st.builds(mavlink.MAVLink_command_long_message, u8, u8, st.sampled_from([176, 400, 0, 65535]),
              u8, *[floats] * 7),
    st.builds(mavlink.MAVLink_heartbeat_message, u8, u8, u8, st.integers(0, 2**32 - 1), u8,
              st.just(3)),
)  # fmt: skip
FAULTS = ("malformed", "truncated", "unknown_message", "unauthorized_system")


@FUZZ
@given(datagrams(gcs_messages))
def test_gcs_link_takes_any_datagram(link: GcsLink, data: list[bytes]) -> None:
    for datagram in data:
        before = link.health.snapshot()
        msgs = deliver(link, datagram)
        after = link.health.snapshot()
        assert after.get("handler_error", 0) == before.get("handler_error", 0), (
            link.health.last_error
        )
        if not msgs:
            assert sum(after.get(k, 0) - before.get(k, 0) for k in FAULTS) > 0


@FUZZ
@given(gcs_messages, st.data())
def test_gcs_answers_or_counts_any_field_values(
    link: GcsLink, msg: mavlink.MAVLink_message, data: st.DataObject
) -> None:
    (decoded,) = link.transport.feed(bytes(msg.pack(mavlink.MAVLink(None, 255, 190))))
    before = link.health.snapshot()
    link._dispatch(decoded)
    after = link.health.snapshot()
    assert after.get("handler_error", 0) == before.get("handler_error", 0), link.health.last_error
    assert after != before  # answered, refused or ignored: counted either way


@FUZZ
@given(gcs_messages, st.data())
def test_signed_link_takes_only_the_exact_packet_once(
    signed_link: GcsLink, msg: mavlink.MAVLink_message, data: st.DataObject
) -> None:
    packet = Signer(KEY).pack(msg)
    damaged = data.draw(mutated(st.just(packet)))
    got = deliver(signed_link, damaged)
    assert all(bytes(m.get_msgbuf()) == packet for m in got)  # only the intact original
    again = deliver(signed_link, packet)
    assert len(got) + len(again) == 1  # taken exactly once, however often it comes
    assert deliver(signed_link, packet) == []
    assert signed_link.health.snapshot().get("handler_error", 0) == 0
