"""``rover-fw teleop`` in a pseudo-terminal, driving the real GCS endpoint in this process.

Keys go in through the pty master; what the endpoint receives and what the
screen shows are checked. Every wait is bounded by a deadline and only ever
waits for an event; nothing asserts how long something took.
"""

from __future__ import annotations

import fcntl
import os
import re
import socket
import struct
import subprocess
import sys
import termios
import threading
from collections.abc import Callable, Iterator

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from support import ManualClock, wait_until
from support.gcs import FakeFirmware

from hal.types import Attitude, EscTelemetry
from rover_fw.config.schema import Gcs
from rover_fw.runtime.gcs.link import GcsLink
from rover_fw.runtime.gcs.manual import ManualScale, axes_from_motion
from rover_fw.runtime.gcs.modes import GcsMode
from rover_fw.runtime.gcs.snapshot import TelemetrySnapshot

DEADLINE_S = 15.0
ANSI = re.compile(rb"\x1b\[[0-9;?]*[ -/]*[@-~]|\x1b[()][0-9A-B]|\x1b[=>]")
SETTINGS = Gcs(endpoint="udpin:127.0.0.1:0", heartbeat_rate_hz=5.0, telemetry_rate_hz=10.0)
SCALE = ManualScale(SETTINGS.manual_max_speed_m_s, SETTINGS.manual_max_yaw_rate_rad_s)


class Terminal:
    """The teleop process on a pty: write keys, read the screen as plain text."""

    def __init__(self, argv: list[str]) -> None:
        master, slave = os.openpty()
        fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 40, 140, 0, 0))
        env = {**os.environ, "TERM": "xterm-256color", "COLUMNS": "140", "LINES": "40"}
        self.proc = subprocess.Popen(
            argv, stdin=slave, stdout=slave, stderr=slave, env=env, start_new_session=True
        )
        os.close(slave)
        self.master = master
        self._raw = bytearray()
        self._lock = threading.Lock()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        while True:
            try:
                chunk = os.read(self.master, 65536)
            except OSError:  # EIO: the child closed the terminal
                return
            if not chunk:
                return
            with self._lock:
                self._raw += chunk

    def text(self) -> str:
        with self._lock:
            return ANSI.sub(b"", bytes(self._raw)).decode("utf-8", errors="replace")

    def mark(self) -> int:
        """Position in the output; :meth:`wait_text` can look only at what comes after it."""
        return len(self.text())

    def send(self, keys: str) -> None:
        os.write(self.master, keys.encode())

    def screen_tail(self) -> str:
        return f"--- screen tail ---\n{self.text()[-1500:]}"

    def wait(self, predicate: Callable[[], object], what: str) -> None:
        """Wait for ``predicate``; a miss shows the end of the screen."""
        wait_until(predicate, what=what, timeout=DEADLINE_S, detail=self.screen_tail)

    def wait_text(self, needle: str, since: int = 0) -> None:
        self.wait(lambda: needle in self.text()[since:], f"screen shows {needle!r}")

    def close(self) -> int | None:
        if self.proc.poll() is None:
            self.proc.kill()
        code = self.proc.wait(timeout=DEADLINE_S)
        self._reader.join(timeout=DEADLINE_S)
        os.close(self.master)
        return code


def sent_axes(rover: FakeFirmware) -> list[tuple[int, int, int]]:
    """The manual commands the endpoint received, as the teleop's stick axes."""
    return [axes_from_motion(c, SCALE) for c in rover.manual_commands()]


def teleop(link: GcsLink) -> Terminal:
    """``rover-fw teleop`` on a pty, connected to ``link``."""
    port = link.local_address()[1]
    argv = [sys.executable, "-m", "rover_fw", "teleop", "--connect", f"udpout:127.0.0.1:{port}"]
    return Terminal([*argv, "--max-time", "90"])


@pytest.fixture
def rig() -> Iterator[tuple[FakeFirmware, GcsLink, Terminal]]:
    esc = tuple(
        EscTelemetry(i, rpm=(i + 1) * 1000.0, voltage=12.3, current=0.5,
                     temperature_c=30.0, error_count=0, stamp=0.0)
        for i in range(4)
    )  # fmt: skip
    rover = FakeFirmware(
        TelemetrySnapshot(
            state="idle",
            attitude=Attitude(0.0, 0.0, yaw=np.pi / 2, yaw_rate=0.0, stamp=0.0),
            esc=esc,
            nearest_obstacle_m=1.75,
        )
    )
    link = GcsLink(SETTINGS, rover.provide, rover.callbacks()).start()
    term = teleop(link)
    try:
        yield rover, link, term
    finally:
        term.close()
        link.close()


def test_teleop_drives_the_endpoint_through_a_terminal(rig) -> None:
    rover, link, term = rig
    # asks for manual mode first, then shows what the rover reports
    term.wait(lambda: rover.modes[:1] == [GcsMode.MANUAL], "manual mode requested")
    for needle in ("manual", "270 deg", "1.75 m", "12.3 V", "FL 1000", "RR 4000"):
        term.wait_text(needle)

    # w: full forward at the default 30% step reaches the endpoint as x=+300
    term.send("w")
    term.wait(lambda: (300, 0, 0) in sent_axes(rover), "x=+300 received")
    # deadman: no further key, and zero follows the forward command
    term.wait(lambda: sent_axes(rover)[-1] == (0, 0, 0), "deadman zero received")
    assert link.health.snapshot().get("manual_refused", 0) == 0

    # + raises the step to 40%; d strafes right, q yaws left
    term.send("+d")
    term.wait(lambda: (0, 400, 0) in sent_axes(rover), "y=+400 received")
    term.send("q")
    term.wait(lambda: any(r == -400 for _, _, r in sent_axes(rover)), "r=-400 received")
    term.wait(lambda: sent_axes(rover)[-1] == (0, 0, 0), "deadman zero after strafe/yaw")

    # space: e-stop reaches the rover and the screen; drive keys stay latched
    term.send("w")
    term.wait(lambda: (400, 0, 0) in sent_axes(rover), "x=+400 received")
    mark = term.mark()
    term.send(" ")
    term.wait(lambda: rover.estops == 1, "e-stop received")
    term.wait_text("E-STOP", since=mark)
    term.wait_text("halted", since=mark)
    n_at_estop = len(sent_axes(rover))
    assert sent_axes(rover)[-1] == (0, 0, 0)  # the e-stop itself carries a zero
    term.send("w")  # ignored while latched
    term.send("m")  # asks for manual again and clears the latch
    term.wait(lambda: rover.modes.count(GcsMode.MANUAL) == 2, "manual asked again")
    term.wait(lambda: len(sent_axes(rover)) > n_at_estop + 3, "commands flow again")
    assert all(axes == (0, 0, 0) for axes in sent_axes(rover)[n_at_estop:])

    term.send("Q")
    term.wait(lambda: term.proc.poll() is not None, "teleop quits on Q")
    assert term.proc.returncode == 0


def test_a_teleop_that_vanishes_mid_drive_stops_the_rover_within_the_deadman() -> None:
    # The link's clock is the test's: the deadman is judged on it, not on how fast the
    # machine is, and "within" is checked on both sides of the timeout.
    clock = ManualClock(100.0)
    rover = FakeFirmware(TelemetrySnapshot(state="idle"))
    link = GcsLink(SETTINGS, rover.provide, rover.callbacks(), clock=clock).start()
    term = teleop(link)
    station = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        term.wait(lambda: rover.modes[:1] == [GcsMode.MANUAL], "manual mode requested")

        def driving() -> bool:
            term.send("w")  # a held key: the terminal repeats it, the teleop keeps driving
            axes = sent_axes(rover)
            return bool(axes) and axes[-1] == (300, 0, 0)

        term.wait(driving, "forward command received")
        term.send("w")
        term.proc.kill()  # the teleop vanishes mid-drive: no zero, no goodbye
        term.proc.wait(timeout=DEADLINE_S)
        # one datagram after everything the teleop sent: once it is seen, all are handled
        beats = link.health.snapshot().get("gcs_heartbeat", 0)
        heartbeat = mavlink.MAVLink_heartbeat_message(
            mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3
        )
        station.sendto(heartbeat.pack(mavlink.MAVLink(None, 255, 190)), link.local_address())
        wait_until(
            lambda: link.health.snapshot().get("gcs_heartbeat", 0) > beats,
            what="the sentinel heartbeat behind the teleop's last datagram",
        )
        assert sent_axes(rover)[-1] == (300, 0, 0)  # it died driving forward

        timeout = SETTINGS.manual_timeout_s
        clock.advance(0.8 * timeout)
        assert link.manual_command().vx > 0  # inside the deadman the command holds
        clock.advance(0.4 * timeout)
        assert link.manual_command().is_zero()  # past it, the control loop reads zero
        wait_until(lambda: sent_axes(rover)[-1] == (0, 0, 0), what="the deadman's zero pushed")
        assert link.health.snapshot().get("manual_timeout") == 1
    finally:
        station.close()
        term.close()
        link.close()


def test_teleop_refuses_a_bad_url_and_a_non_terminal() -> None:
    base = [sys.executable, "-m", "rover_fw", "teleop", "--connect"]
    out = subprocess.run(
        [*base, "udp:127.0.0.1:14550"], capture_output=True, text=True, timeout=60, check=False
    )
    assert out.returncode == 2 and "'udp' is not one of" in out.stderr
    out = subprocess.run(
        [*base, "udpout:127.0.0.1:9"],
        stdin=subprocess.DEVNULL,
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert out.returncode == 2 and "stdin must be a terminal" in out.stderr
