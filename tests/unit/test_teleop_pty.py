"""``rover-fw teleop`` in a pseudo-terminal, driving the real GCS endpoint in this process.

Keys go in through the pty master; what the endpoint receives and what the
screen shows are checked. Every wait is bounded by a deadline and only ever
waits for an event; nothing asserts how long something took.
"""

from __future__ import annotations

import fcntl
import os
import re
import struct
import subprocess
import sys
import termios
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, replace

import numpy as np
import pytest

from hal.types import Attitude, EscTelemetry, MotionCommand
from rover_fw.config.schema import Gcs
from rover_fw.runtime.gcs.link import GcsCallbacks, GcsLink
from rover_fw.runtime.gcs.manual import ManualScale, axes_from_motion
from rover_fw.runtime.gcs.modes import GcsMode
from rover_fw.runtime.gcs.snapshot import TelemetrySnapshot

DEADLINE_S = 15.0
ANSI = re.compile(rb"\x1b\[[0-9;?]*[ -/]*[@-~]|\x1b[()][0-9A-B]|\x1b[=>]")
SETTINGS = Gcs(endpoint="udpin:127.0.0.1:0", heartbeat_rate_hz=5.0, telemetry_rate_hz=10.0)
SCALE = ManualScale(SETTINGS.manual_max_speed_m_s, SETTINGS.manual_max_yaw_rate_rad_s)


@dataclass
class Rover:
    """Firmware stand-in: a state the link's callbacks change, telemetry it reports."""

    snapshot: TelemetrySnapshot
    commands: list[MotionCommand] = field(default_factory=list)
    modes: list[GcsMode] = field(default_factory=list)
    estops: int = 0
    lock: threading.Lock = field(default_factory=threading.Lock)

    def provide(self) -> TelemetrySnapshot:
        with self.lock:
            return self.snapshot

    def request_mode(self, mode: GcsMode) -> bool:
        with self.lock:
            self.modes.append(mode)
            state = {"manual": "manual", "hold": "halted", "auto": "navigate"}[mode]
            self.snapshot = replace(self.snapshot, state=state)
        return True

    def estop(self) -> None:
        with self.lock:
            self.estops += 1
            self.snapshot = replace(self.snapshot, state="halted")

    def on_manual(self, cmd: MotionCommand) -> None:
        with self.lock:
            self.commands.append(cmd)

    def axes(self) -> list[tuple[int, int, int]]:
        with self.lock:
            return [axes_from_motion(c, SCALE) for c in self.commands]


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

    def wait_text(self, needle: str, since: int = 0) -> None:
        wait_until(lambda: needle in self.text()[since:], f"screen shows {needle!r}", self)

    def close(self) -> int | None:
        if self.proc.poll() is None:
            self.proc.kill()
        code = self.proc.wait(timeout=DEADLINE_S)
        self._reader.join(timeout=DEADLINE_S)
        os.close(self.master)
        return code


def wait_until(pred: Callable[[], bool], what: str, term: Terminal | None = None) -> None:
    end = time.monotonic() + DEADLINE_S
    while time.monotonic() < end:
        if pred():
            return
        time.sleep(0.01)
    tail = term.text()[-1500:] if term is not None else ""
    raise AssertionError(f"{what}: not within {DEADLINE_S} s\n--- screen tail ---\n{tail}")


@pytest.fixture
def rig() -> Iterator[tuple[Rover, GcsLink, Terminal]]:
    esc = tuple(
        EscTelemetry(i, rpm=(i + 1) * 1000.0, voltage=12.3, current=0.5,
                     temperature_c=30.0, error_count=0, stamp=0.0)
        for i in range(4)
    )  # fmt: skip
    rover = Rover(
        TelemetrySnapshot(
            state="idle",
            attitude=Attitude(0.0, 0.0, yaw=np.pi / 2, yaw_rate=0.0, stamp=0.0),
            esc=esc,
            nearest_obstacle_m=1.75,
        )
    )
    link = GcsLink(
        SETTINGS, rover.provide, GcsCallbacks(rover.request_mode, rover.estop, rover.on_manual)
    ).start()
    port = link.local_address()[1]
    argv = [sys.executable, "-m", "rover_fw", "teleop", "--connect", f"udpout:127.0.0.1:{port}"]
    term = Terminal([*argv, "--max-time", "90"])
    try:
        yield rover, link, term
    finally:
        term.close()
        link.close()


def test_teleop_drives_the_endpoint_through_a_terminal(rig) -> None:
    rover, link, term = rig
    # asks for manual mode first, then shows what the rover reports
    wait_until(lambda: rover.modes[:1] == [GcsMode.MANUAL], "manual mode requested", term)
    for needle in ("manual", "270 deg", "1.75 m", "12.3 V", "FL 1000", "RR 4000"):
        term.wait_text(needle)

    # w: full forward at the default 30% step reaches the endpoint as x=+300
    term.send("w")
    wait_until(lambda: (300, 0, 0) in rover.axes(), "x=+300 received", term)
    # deadman: no further key, and zero follows the forward command
    wait_until(lambda: rover.axes()[-1] == (0, 0, 0), "deadman zero received", term)
    assert link.health.snapshot().get("manual_refused", 0) == 0

    # + raises the step to 40%; d strafes right, q yaws left
    term.send("+d")
    wait_until(lambda: (0, 400, 0) in rover.axes(), "y=+400 received", term)
    term.send("q")
    wait_until(lambda: any(r == -400 for _, _, r in rover.axes()), "r=-400 received", term)
    wait_until(lambda: rover.axes()[-1] == (0, 0, 0), "deadman zero after strafe/yaw", term)

    # space: e-stop reaches the rover and the screen; drive keys stay latched
    term.send("w")
    wait_until(lambda: (400, 0, 0) in rover.axes(), "x=+400 received", term)
    mark = term.mark()
    term.send(" ")
    wait_until(lambda: rover.estops == 1, "e-stop received", term)
    term.wait_text("E-STOP", since=mark)
    term.wait_text("halted", since=mark)
    n_at_estop = len(rover.axes())
    assert rover.axes()[-1] == (0, 0, 0)  # the e-stop itself carries a zero
    term.send("w")  # ignored while latched
    term.send("m")  # asks for manual again and clears the latch
    wait_until(lambda: rover.modes.count(GcsMode.MANUAL) == 2, "manual asked again", term)
    wait_until(lambda: len(rover.axes()) > n_at_estop + 3, "commands flow again", term)
    assert all(axes == (0, 0, 0) for axes in rover.axes()[n_at_estop:])

    term.send("Q")
    wait_until(lambda: term.proc.poll() is not None, "teleop quits on Q", term)
    assert term.proc.returncode == 0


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
