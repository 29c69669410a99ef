"""Who may command the rover: signed, fresh packets from allowed systems and peers only.

Signing cases go through :func:`support.gcs.deliver` on a link that is not started, so
each packet's fate is checked at once, without waiting on the link's thread; the peer
filter needs real sockets and runs on loopback.
"""

from __future__ import annotations

import socket
from collections.abc import Iterator

import pytest
from pydantic import ValidationError
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from support import wait_until
from support.gcs import FakeFirmware, Signer, deliver

from rover_fw.config.schema import Gcs
from rover_fw.runtime.gcs.link import GcsLink
from rover_fw.runtime.gcs.modes import GcsMode
from rover_fw.runtime.gcs.signing import NEW_STREAM_WINDOW, key_from_passphrase

KEY = key_from_passphrase("rover-fw security test")
FLAG = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED


def manual_request() -> mavlink.MAVLink_message:
    """SET_MODE MANUAL for our system 1: the command each case tries to get through."""
    return mavlink.MAVLink_set_mode_message(1, FLAG, 0)


def unsigned(msg: mavlink.MAVLink_message, system_id: int = 255) -> bytes:
    return bytes(msg.pack(mavlink.MAVLink(None, system_id, 190)))


@pytest.fixture
def firmware() -> FakeFirmware:
    return FakeFirmware()


def _idle_link(firmware: FakeFirmware, **settings: object) -> Iterator[GcsLink]:
    link = GcsLink(
        Gcs(endpoint="udpin:127.0.0.1:0", **settings), firmware.provide, firmware.callbacks()
    )
    yield link
    link.close()


@pytest.fixture
def signed(firmware: FakeFirmware) -> Iterator[GcsLink]:
    """A signing link that is never started: the test hands it each datagram."""
    yield from _idle_link(firmware, signing_key=KEY.hex())


@pytest.fixture
def open_link(firmware: FakeFirmware) -> Iterator[GcsLink]:
    yield from _idle_link(firmware)


def test_wrong_key_unsigned_replayed_and_rewound_packets_are_refused_and_counted(
    signed: GcsLink, firmware: FakeFirmware
) -> None:
    station = Signer(KEY)
    assert deliver(signed, Signer(key_from_passphrase("guess")).pack(manual_request())) == []
    assert deliver(signed, unsigned(manual_request())) == []
    assert firmware.modes == []

    packet = station.pack(manual_request())
    assert len(deliver(signed, packet)) == 1
    assert firmware.modes == [GcsMode.MANUAL]

    assert deliver(signed, packet) == []  # the same packet again: a replay
    station.mav.signing.timestamp -= 50  # a sender whose clock went back
    assert deliver(signed, station.pack(manual_request())) == []
    assert firmware.modes == [GcsMode.MANUAL]

    station.mav.signing.timestamp += 1000  # its clock moves on: accepted again
    assert len(deliver(signed, station.pack(manual_request()))) == 1
    assert firmware.modes == [GcsMode.MANUAL, GcsMode.MANUAL]

    counts = signed.health.snapshot()
    assert counts.get("bad_signature") == 1
    assert counts.get("unsigned_rejected") == 1
    assert counts.get("replayed") == 2
    assert signed.transport.error_count() == 4  # SYS_STATUS errors_comm shows them


def test_a_new_stream_far_behind_our_clock_is_refused(signed: GcsLink) -> None:
    ours = signed.transport.mav.signing.timestamp
    late = Signer(KEY, link_id=9, timestamp=ours - 2 * NEW_STREAM_WINDOW)
    assert deliver(signed, late.pack(manual_request())) == []
    assert signed.health.snapshot().get("stale_timestamp") == 1
    recent = Signer(KEY, link_id=10, timestamp=ours - NEW_STREAM_WINDOW // 2)
    assert len(deliver(signed, recent.pack(manual_request()))) == 1


def test_a_forged_future_timestamp_does_not_lock_the_ground_station_out(
    signed: GcsLink, firmware: FakeFirmware
) -> None:
    # pymavlink's own check stores a stream's timestamp before it compares the signature:
    # one forged packet naming the station's stream with the largest timestamp would make
    # every real packet after it "old". Ours moves the stream only for a valid signature.
    station = Signer(KEY)
    forger = Signer(key_from_passphrase("guess"), timestamp=2**48 - 100)
    assert deliver(signed, forger.pack(manual_request())) == []
    assert len(deliver(signed, station.pack(manual_request()))) == 1
    assert firmware.modes == [GcsMode.MANUAL]
    assert signed.health.snapshot().get("bad_signature") == 1


def test_only_allowed_system_ids_are_heard(open_link: GcsLink, firmware: FakeFirmware) -> None:
    assert open_link.settings.allowed_system_ids == (255,)
    heartbeat = mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3
    )
    for system_id in (254, 1, 42):
        deliver(open_link, unsigned(manual_request(), system_id))
        deliver(open_link, unsigned(heartbeat, system_id))
    assert firmware.modes == [] and open_link.gcs_heartbeat_age() is None
    assert open_link.health.snapshot().get("unauthorized_system") == 6
    deliver(open_link, unsigned(manual_request(), 255))
    assert firmware.modes == [GcsMode.MANUAL]


def test_a_udp_endpoint_takes_datagrams_only_from_allowed_peers(firmware: FakeFirmware) -> None:
    allowed = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    other = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    for sock in (allowed, other):
        sock.bind(("127.0.0.1", 0))
        sock.setblocking(False)
    settings = Gcs(
        endpoint="udpin:127.0.0.1:0",
        heartbeat_rate_hz=20.0,
        allowed_peers=[f"127.0.0.1:{allowed.getsockname()[1]}"],
    )
    link = GcsLink(settings, firmware.provide, firmware.callbacks()).start()
    rover = link.local_address()
    heartbeat = mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3
    )
    parser = mavlink.MAVLink(None)
    parser.robust_parsing = True

    def heartbeats(sock: socket.socket) -> int:
        """HEARTBEATs the rover sent to ``sock`` so far (reads what is waiting)."""
        seen = 0
        while True:
            try:
                data = sock.recv(65535)
            except BlockingIOError:
                return seen
            msgs = parser.parse_buffer(data) or []
            seen += sum(1 for m in msgs if m.get_type() == "HEARTBEAT")

    try:
        other.sendto(unsigned(heartbeat), rover)
        other.sendto(unsigned(manual_request()), rover)
        wait_until(
            lambda: link.health.snapshot().get("unauthorized_peer", 0) == 2,
            what="both datagrams of the other peer dropped",
        )
        allowed.sendto(unsigned(heartbeat), rover)
        received = [0]

        def allowed_heard() -> bool:
            received[0] += heartbeats(allowed)
            return received[0] >= 3

        wait_until(allowed_heard, what="three HEARTBEATs to the allowed peer")
        assert heartbeats(other) == 0  # never learnt as a client: no telemetry either
        allowed.sendto(unsigned(manual_request()), rover)
        wait_until(lambda: firmware.modes == [GcsMode.MANUAL], what="the allowed peer's request")
        assert link.health.snapshot().get("unauthorized_peer") == 2
    finally:
        link.close()
        allowed.close()
        other.close()


@pytest.mark.parametrize(
    ("settings", "problem"),
    [
        ({"allowed_system_ids": []}, "at least 1 item"),
        ({"allowed_system_ids": [0]}, "greater than or equal to 1"),
        ({"allowed_peers": ["localhost"]}, "is not IP or IP:PORT"),
        ({"allowed_peers": ["127.0.0.1:0"]}, "is not IP or IP:PORT"),
        ({"endpoint": "tcpin:0.0.0.0:5760", "allowed_peers": ["10.0.0.2"]}, "udpin/udpout"),
    ],
)
def test_allow_lists_are_checked_with_the_config(settings: dict, problem: str) -> None:
    with pytest.raises(ValidationError, match=problem):
        Gcs(**settings)
