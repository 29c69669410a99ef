"""Teleop logic without a terminal: keys -> axes with the deadman, the session, the client view."""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass, field

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from rich.console import Console
from support import ManualClock

from rover_fw.runtime.gcs.modes import GcsMode
from rover_fw.teleop.client import TeleopClient, VehicleView
from rover_fw.teleop.drive import SPEED_STEPS, Action, DriveKeys
from rover_fw.teleop.screen import render
from rover_fw.teleop.session import TeleopSession


def test_each_key_drives_its_axis_and_lapses_after_the_deadman() -> None:
    keys = DriveKeys(deadman_s=0.5, speed=0.3)
    assert keys.axes(0.0) == (0, 0, 0)
    assert keys.press("w", 1.0) is Action.DRIVE
    assert keys.axes(1.2) == (300, 0, 0)
    keys.press("a", 1.3)
    keys.press("e", 1.3)
    assert keys.axes(1.4) == (300, -300, 300)
    assert keys.axes(1.6) == (0, -300, 300)  # w not repeated for 0.6 s: that axis is zero
    assert keys.axes(1.81) == (0, 0, 0)  # no key for more than 0.5 s: all zero
    keys.press("s", 2.0)
    keys.press("d", 2.0)
    keys.press("q", 2.0)
    assert keys.axes(2.0) == (-300, 300, -300)
    keys.press("x", 2.1)
    assert keys.axes(2.1) == (0, 0, 0)


def test_speed_steps_clamp_and_apply_to_held_axes() -> None:
    keys = DriveKeys(speed=0.9)
    keys.press("w", 0.0)
    keys.press("+", 0.0)
    assert keys.speed == 1.0 and keys.axes(0.1) == (1000, 0, 0)
    keys.press("=", 0.0)
    assert keys.speed == 1.0
    for _ in range(20):
        keys.press("-", 0.0)
    assert keys.speed == SPEED_STEPS[0] and keys.axes(0.1) == (100, 0, 0)
    with pytest.raises(ValueError, match="not one of the steps"):
        DriveKeys(speed=0.25)


def test_estop_latches_until_manual_is_asked_for() -> None:
    keys = DriveKeys()
    keys.press("w", 0.0)
    assert keys.press(" ", 0.1) is Action.ESTOP
    assert keys.estopped and keys.axes(0.1) == (0, 0, 0)
    assert keys.press("w", 0.2) is Action.NONE and keys.axes(0.2) == (0, 0, 0)
    assert keys.press("m", 0.3) is Action.MANUAL and not keys.estopped
    assert keys.axes(0.3) == (0, 0, 0)  # the old press does not come back
    assert keys.press("Q", 0.4) is Action.QUIT and keys.press("\x03", 0.4) is Action.QUIT
    assert keys.press("z", 0.4) is Action.NONE


@dataclass
class FakeClient:
    """Records what the session sends; the view is set by the test."""

    view: VehicleView = field(default_factory=lambda: VehicleView(system_id=1))
    sent: list[tuple[int, int, int]] = field(default_factory=list)
    modes: list[GcsMode] = field(default_factory=list)
    estops: int = 0
    heartbeats: int = 0
    mode_answer: tuple[GcsMode, int] | None = None

    def send_heartbeat(self) -> None:
        self.heartbeats += 1

    def send_manual(self, x: int, y: int, r: int) -> bool:
        self.sent.append((x, y, r))
        return True

    def request_mode(self, mode: GcsMode) -> bool:
        self.modes.append(mode)
        return True

    def estop(self) -> bool:
        self.estops += 1
        return True

    def heartbeat_age(self) -> float | None:
        return 0.1


@pytest.fixture
def session() -> Iterator[tuple[TeleopSession, FakeClient, ManualClock]]:
    client, clock = FakeClient(), ManualClock(100.0)
    yield TeleopSession(client, DriveKeys(), url="udpout:x:1", clock=clock), client, clock


def test_session_asks_for_manual_then_streams_at_its_rate(session) -> None:
    s, client, clock = session
    s.tick()
    assert client.modes == [GcsMode.MANUAL] and client.sent == [] and client.heartbeats == 1
    clock.t += 0.5
    s.tick()
    assert client.modes == [GcsMode.MANUAL]  # retried only once a second
    clock.t += 0.6
    s.tick()
    assert client.modes == [GcsMode.MANUAL] * 2
    client.view.state = "manual"
    clock.t += 0.05
    s.tick()
    s.on_keys(b"w")
    s.tick()  # a key change goes out at once, not on the next period
    assert client.sent[-2:] == [(0, 0, 0), (300, 0, 0)]
    sent = len(client.sent)
    clock.t += 0.01
    s.tick()
    assert len(client.sent) == sent  # 20 Hz: not again within 50 ms
    clock.t += 0.6
    s.tick()
    assert client.sent[-1] == (0, 0, 0)  # deadman
    assert len(client.modes) == 2


def test_session_estop_hold_and_refused_manual(session) -> None:
    s, client, clock = session
    client.view.state = "manual"
    s.on_keys(b" ")
    assert client.estops == 1 and s.keys.estopped and not s.want_manual
    client.view.state = "halted"
    clock.t += 2
    s.tick()
    assert client.modes == [] and client.sent == []  # nothing sent outside manual mode
    s.on_keys(b"m")
    s.tick()
    assert client.modes == [GcsMode.MANUAL]
    client.mode_answer = (GcsMode.MANUAL, mavlink.MAV_RESULT_DENIED)
    clock.t += 2
    s.tick()
    assert client.modes == [GcsMode.MANUAL] and "refused manual" in s.note
    s.on_keys(b"h")
    assert client.modes[-1] is GcsMode.HOLD


def _client() -> TeleopClient:
    return TeleopClient("udpin:127.0.0.1:0")  # binds a free loopback port, sends nothing here


def _from(msg: mavlink.MAVLink_message, system: int = 1) -> mavlink.MAVLink_message:
    buf = msg.pack(mavlink.MAVLink(None, system, 1))
    return mavlink.MAVLink(None).parse_buffer(buf)[0]


def test_client_view_follows_the_rover_it_locked_onto() -> None:
    client = _client()
    try:
        gcs = mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)
        assert client._apply(_from(gcs, system=7)) == 0  # another ground station
        flags = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        rover = mavlink.MAVLink_heartbeat_message(10, 3, flags, 101, 4, 3)
        assert client._apply(_from(rover)) == 1
        assert client.view.state == "look_around" and client.view.armed and client.connected
        assert client._apply(_from(rover, system=2)) == 0  # a second rover is ignored
        named = mavlink.MAVLink_named_value_float_message
        client._apply(_from(named(0, b"rpm_rl", -250.0)))
        client._apply(_from(named(0, b"obstacle_m", 0.75)))
        client._apply(_from(named(0, b"nav_0_0", 0.3)))
        client._apply(_from(mavlink.MAVLink_vfr_hud_message(0.2, 0.2, 45, 10, 0, 0)))
        client._apply(_from(mavlink.MAVLink_statustext_message(6, b"state a -> b")))
        assert client.view.rpm == {"rear_left": -250.0} and client.view.obstacle_m == 0.75
        assert (client.view.heading_deg, list(client.view.texts)) == (45, ["state a -> b"])
        client._pending_mode = GcsMode.MANUAL
        client._apply(_from(mavlink.MAVLink_command_ack_message(176, 0)))
        assert client.view.state == "manual" and client.view.last_ack == "DO_SET_MODE: ACCEPTED"
        assert client.mode_answer == (GcsMode.MANUAL, 0)
    finally:
        client.close()


def test_screen_shows_telemetry_and_the_estop() -> None:
    view = VehicleView(system_id=1, state="manual", heading_deg=90, obstacle_m=0.42)
    view.rpm["front_right"] = -1200.0
    console = Console(width=140, record=True, force_terminal=False)
    console.print(
        render(view, url="u", heartbeat_age=0.3, axes=(0, -400, 0), speed=0.4, estopped=True)
    )
    text = console.export_text()
    for needle in ("manual", "90 deg", "0.42 m", "FR -1200", "y  -400", "40%", "E-STOP"):
        assert needle in text
    console = Console(width=140, record=True, force_terminal=False)
    console.print(render(VehicleView(), url="u", heartbeat_age=None, axes=(0, 0, 0),
                         speed=0.3, estopped=False))  # fmt: skip
    assert "waiting for the rover's heartbeat" in console.export_text()


def test_client_signs_when_given_the_rovers_key() -> None:
    """Teleop against a signing rover: its heartbeat, mode request and stick all get in."""
    from rover_fw.config.schema import Gcs
    from rover_fw.runtime.gcs.link import GcsCallbacks, GcsLink
    from rover_fw.runtime.gcs.signing import key_from_passphrase
    from rover_fw.runtime.gcs.snapshot import TelemetrySnapshot

    key = key_from_passphrase("teleop")
    state = {"now": "idle"}
    modes: list[GcsMode] = []

    def enter(mode: GcsMode) -> bool:
        modes.append(mode)
        state["now"] = "manual"
        return True

    link = GcsLink(
        Gcs(endpoint="udpin:127.0.0.1:0", heartbeat_rate_hz=20.0, signing_key=key.hex()),
        lambda: TelemetrySnapshot(state=state["now"]),
        GcsCallbacks(enter, lambda: None),
    ).start()
    client = TeleopClient(f"udpout:127.0.0.1:{link.local_address()[1]}", key=key, link_id=2)
    try:
        end = time.monotonic() + 10.0
        while not client.connected and time.monotonic() < end:
            client.send_heartbeat()
            client.receive(0.05)
        assert client.connected and client.view.state == "idle"
        assert client.request_mode(GcsMode.MANUAL)
        while client.mode_answer is None and time.monotonic() < end:
            client.receive(0.05)
        assert client.mode_answer == (GcsMode.MANUAL, 0) and modes == [GcsMode.MANUAL]
        assert client.send_manual(200, 0, 0)
        while not link.health.snapshot().get("manual_accepted") and time.monotonic() < end:
            time.sleep(0.01)
        assert link.manual_command().vx == pytest.approx(0.1)
        counts = link.health.snapshot()
        assert counts.get("unsigned_rejected", 0) == 0 and counts.get("bad_signature", 0) == 0
    finally:
        client.close()
        link.close()
