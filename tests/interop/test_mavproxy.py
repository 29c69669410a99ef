"""MAVProxy from PyPI, headless on loopback, against the rover's GCS endpoint.

MAVProxy lives in its own venv (``.venv-mavproxy/`` in the checkout, or
``$ROVER_FW_MAVPROXY_VENV``), created on first use from requirements.txt beside
this file; it pulls opencv-python and vtk, which stay out of the firmware venv.
The test is skipped, with the reason, when that install cannot be done.
MAVProxy is driven through its stdin like an operator at its prompt.
"""

from __future__ import annotations

import fcntl
import os
import subprocess
import sys
import threading
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from support import wait_until
from support.gcs import FakeFirmware
from support.links import free_udp_port

from rover_fw.config.schema import Gcs
from rover_fw.runtime.gcs.link import GcsLink
from rover_fw.runtime.gcs.modes import GcsMode
from rover_fw.runtime.gcs.signing import key_from_passphrase

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[2]
REQUIREMENTS = Path(__file__).with_name("requirements.txt")
VENV = Path(os.environ.get("ROVER_FW_MAVPROXY_VENV", ROOT / ".venv-mavproxy"))
INSTALL_TIMEOUT_S = 1200
DEADLINE_S = 30.0
PASSPHRASE = "rover-fw-interop"  # one word: MAVProxy takes the first argument


def _install_mavproxy() -> Path:
    """The mavproxy.py of the pinned venv, (re)built when requirements.txt changed."""
    wanted = REQUIREMENTS.read_text()
    stamp = VENV / ".rover-fw-installed"
    script = VENV / "bin" / "mavproxy.py"
    VENV.parent.mkdir(parents=True, exist_ok=True)
    with open(VENV.parent / f".{VENV.name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # two test runs never build it at once
        if stamp.is_file() and stamp.read_text() == wanted and script.is_file():
            return script
        steps = (
            [sys.executable, "-m", "venv", "--clear", str(VENV)],
            [str(VENV / "bin" / "python"), "-m", "pip", "install", "-q", "-r", str(REQUIREMENTS)],
        )
        for step in steps:
            try:
                done = subprocess.run(
                    step, capture_output=True, text=True, timeout=INSTALL_TIMEOUT_S, check=False
                )
            except subprocess.TimeoutExpired:
                pytest.skip(f"MAVProxy install timed out after {INSTALL_TIMEOUT_S} s: {step}")
            if done.returncode != 0:
                tail = (done.stderr or done.stdout).strip().splitlines()[-3:]
                pytest.skip(
                    "MAVProxy could not be installed from PyPI (no network?): " + " | ".join(tail)
                )
        stamp.write_text(wanted)
    return script


@pytest.fixture(scope="module")
def mavproxy_script() -> Path:
    return _install_mavproxy()


class MavProxy:
    """mavproxy.py at its prompt, fed through stdin; its output collected line by line."""

    def __init__(self, script: Path, master: str, home: Path) -> None:
        env = {**os.environ, "HOME": str(home)}  # no ~/.mavproxyrc of the user's
        self.proc = subprocess.Popen(
            [
                str(script),
                f"--master={master}",
                "--no-state",
                "--mav20",
                "--default-modules=signing,mode,arm,cmdlong,message",
            ],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            cwd=home,
            env=env,
        )
        self._lines: list[str] = []
        self._lock = threading.Lock()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            with self._lock:
                self._lines.append(line)

    def output(self) -> str:
        with self._lock:
            return "".join(self._lines)

    def send(self, command: str) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()

    def output_tail(self) -> str:
        return f"--- MAVProxy ---\n{self.output()[-2000:]}"

    def wait(self, predicate: Callable[[], object], what: str) -> None:
        """Wait for ``predicate``; a miss shows the end of MAVProxy's output."""
        wait_until(predicate, what=what, timeout=DEADLINE_S, interval=0.02, detail=self.output_tail)

    def wait_output(self, needle: str, since: int = 0) -> None:
        self.wait(lambda: needle in self.output()[since:], f"MAVProxy prints {needle!r}")

    def close(self) -> None:
        if self.proc.poll() is None and self.proc.stdin is not None:
            self.proc.stdin.close()  # end of input: MAVProxy stops by itself
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=10)
        self._reader.join(timeout=10)


@pytest.fixture
def rover() -> FakeFirmware:
    return FakeFirmware()


@pytest.fixture
def udpout_rig(mavproxy_script, rover, tmp_path) -> Iterator[tuple[GcsLink, MavProxy]]:
    """The usual deployment: the rover sends to a ground station listening on a port."""
    port = free_udp_port()
    link = GcsLink(
        Gcs(endpoint=f"udpout:127.0.0.1:{port}", heartbeat_rate_hz=4.0),
        rover.provide,
        rover.callbacks(),
    )
    mavproxy = MavProxy(mavproxy_script, f"udpin:127.0.0.1:{port}", tmp_path)
    link.start()
    try:
        yield link, mavproxy
    finally:
        mavproxy.close()
        link.close()


def test_mavproxy_sees_the_rover_switches_modes_drives_and_stops_it(udpout_rig, rover) -> None:
    link, mp = udpout_rig
    mp.wait_output("Detected vehicle 1:1")
    mp.wait_output("Mode(100)")  # idle: our own number, shown raw

    mark = len(mp.output())
    mp.send("mode MANUAL")  # MAVProxy maps the name with ArduRover's table
    mp.wait_output("DO_SET_MODE: ACCEPTED", since=mark)
    mp.wait_output("Mode MANUAL", since=mark)  # and reads our HEARTBEAT back as MANUAL
    mp.wait_output("AP: state idle -> manual", since=mark)  # STATUSTEXT
    assert rover.modes == [GcsMode.MANUAL]

    mp.send("message MANUAL_CONTROL 1 500 -1000 32767 250 0")
    mp.wait(lambda: any(not c.is_zero() for c in rover.manual_commands()), "MANUAL_CONTROL")
    cmd = next(c for c in rover.manual_commands() if not c.is_zero())
    assert (cmd.vx, cmd.vy, cmd.yaw_rate) == pytest.approx((0.25, 0.5, -0.25))
    mp.wait(lambda: [c.is_zero() for c in rover.manual_commands()[-1:]] == [True], "deadman")

    mark = len(mp.output())
    mp.send("mode HOLD")
    mp.wait_output("Mode HOLD", since=mark)
    mp.send("mode AUTO")
    mp.wait_output("Mode AUTO", since=mark)
    mp.send("disarm")
    mp.wait_output("COMPONENT_ARM_DISARM: ACCEPTED", since=mark)
    mp.wait_output("AP: E-STOP from ground station", since=mark)
    assert rover.estops == 1 and rover.modes[1:] == [GcsMode.HOLD, GcsMode.AUTO]

    rover.set(halt_reason="lidar: obstacle 0.20 m ahead")
    mp.wait_output("AP: halt: lidar: obstacle 0.20 m ahead", since=mark)
    counts = link.health.snapshot()
    assert counts["gcs_heartbeat"] >= 1 and counts.get("malformed", 0) == 0


def test_mavproxy_commands_need_the_signing_key_when_one_is_set(
    mavproxy_script, rover, tmp_path
) -> None:
    key = key_from_passphrase(PASSPHRASE)  # what MAVProxy's `signing key` derives
    link = GcsLink(
        Gcs(endpoint="udpin:127.0.0.1:0", heartbeat_rate_hz=4.0, signing_key=key.hex()),
        rover.provide,
        rover.callbacks(),
    ).start()
    mp = MavProxy(mavproxy_script, f"udpout:127.0.0.1:{link.local_address()[1]}", tmp_path)
    try:
        mp.wait_output("Detected vehicle 1:1")
        mp.send("mode MANUAL")  # unsigned: refused and counted, no ACK
        mp.wait(lambda: link.health.snapshot().get("unsigned_rejected", 0) >= 1, "refusal")
        mp.send(f"signing key {PASSPHRASE}")
        mp.wait_output("Setup signing key")
        mark = len(mp.output())
        mp.send("mode MANUAL")
        mp.wait_output("DO_SET_MODE: ACCEPTED", since=mark)
        mp.wait_output("Mode MANUAL", since=mark)
        assert rover.modes == [GcsMode.MANUAL]
    finally:
        mp.close()
        link.close()
