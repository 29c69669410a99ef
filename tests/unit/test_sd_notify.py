"""The sd_notify datagrams the service's watchdog relies on (no systemd needed: a socket)."""

from __future__ import annotations

import os
import socket
import uuid
from pathlib import Path

import pytest

from rover_fw.runtime.sd_notify import SystemdNotifier


class FakeClock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


@pytest.fixture
def listener(tmp_path: Path):
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    path = tmp_path / "notify"
    sock.bind(str(path))
    sock.settimeout(0.5)
    yield sock, str(path)
    sock.close()


def _received(sock: socket.socket) -> list[str]:
    sock.setblocking(False)
    out = []
    while True:
        try:
            out.append(sock.recv(4096).decode())
        except BlockingIOError:
            return out


def test_outside_systemd_every_call_is_a_no_op() -> None:
    notifier = SystemdNotifier.from_environment({})
    assert not notifier.enabled
    notifier.alive()
    notifier.stopping()
    assert notifier.sent == 0 and notifier.failed == 0


def test_ready_once_then_watchdog_every_half_period(listener) -> None:
    sock, path = listener
    clock = FakeClock()
    env = {"NOTIFY_SOCKET": path, "WATCHDOG_USEC": "3000000", "WATCHDOG_PID": str(os.getpid())}
    notifier = SystemdNotifier.from_environment(env)
    assert notifier.watchdog_s == 3.0
    notifier._monotonic = clock  # the control loop's 50 Hz ticks, on a clock we move
    for _ in range(10):
        notifier.alive()
    assert _received(sock) == ["READY=1", "WATCHDOG=1"]
    clock.t += 1.4
    notifier.alive()
    assert _received(sock) == []
    clock.t += 0.2
    notifier.alive()
    notifier.stopping()
    assert _received(sock) == ["WATCHDOG=1", "STOPPING=1"]
    notifier.close()


def test_abstract_socket_names() -> None:
    name = f"rover-fw-test-{uuid.uuid4().hex}"
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind("\0" + name)
    try:
        notifier = SystemdNotifier.from_environment({"NOTIFY_SOCKET": "@" + name})
        notifier.alive()
        assert _received(sock) == ["READY=1"]  # no WATCHDOG_USEC: no watchdog pings
    finally:
        sock.close()


def test_watchdog_meant_for_another_process_is_not_fed(listener) -> None:
    _, path = listener
    env = {"NOTIFY_SOCKET": path, "WATCHDOG_USEC": "3000000", "WATCHDOG_PID": "1"}
    assert SystemdNotifier.from_environment(env).watchdog_s is None


def test_a_vanished_socket_is_counted_never_raised(tmp_path: Path) -> None:
    notifier = SystemdNotifier(str(tmp_path / "gone"), watchdog_s=1.0)
    notifier.alive()
    notifier.alive()
    assert notifier.sent == 0 and notifier.failed >= 2
