"""Both ends of a ground-station link: the firmware behind it, and a ground station.

``Peer`` talks to a running link over loopback; ``Signer`` and ``deliver`` hand a link
that is not started one datagram at a time, for tests that must not wait on threads.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from hal.types import MotionCommand
from rover_fw.runtime.gcs.link import GcsCallbacks, GcsLink
from rover_fw.runtime.gcs.modes import GcsMode
from rover_fw.runtime.gcs.snapshot import TelemetrySnapshot

from .polling import wait_until

#: The rover state each GCS mode request leads to.
MODE_STATE = {GcsMode.MANUAL: "manual", GcsMode.HOLD: "halted", GcsMode.AUTO: "navigate"}


@dataclass
class FakeFirmware:
    """Stand-in for ``Firmware`` behind a ``GcsLink``: records what the link asks of it.

    The link calls in from its own thread, so every read and change takes ``lock``.
    ``refuse_auto`` makes AUTO fail, as it does without a target.
    """

    snapshot: TelemetrySnapshot = field(default_factory=TelemetrySnapshot)
    commands: list[MotionCommand] = field(default_factory=list)
    modes: list[GcsMode] = field(default_factory=list)
    estops: int = 0
    refuse_auto: bool = False
    lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def provide(self) -> TelemetrySnapshot:
        with self.lock:
            return self.snapshot

    def set(self, **changes: object) -> None:
        """Change what the next telemetry reports."""
        with self.lock:
            self.snapshot = replace(self.snapshot, **changes)  # type: ignore[arg-type]

    def request_mode(self, mode: GcsMode) -> bool:
        with self.lock:
            self.modes.append(mode)
        if mode is GcsMode.AUTO and self.refuse_auto:
            return False
        self.set(state=MODE_STATE[mode])
        return True

    def estop(self) -> None:
        with self.lock:
            self.estops += 1
        self.set(state="halted", moving=False)

    def on_manual(self, command: MotionCommand) -> None:
        with self.lock:
            self.commands.append(command)

    def manual_commands(self) -> list[MotionCommand]:
        """A copy of the manual commands so far, safe to read while the link runs."""
        with self.lock:
            return list(self.commands)

    def callbacks(self) -> GcsCallbacks:
        return GcsCallbacks(self.request_mode, self.estop, self.on_manual)


class Peer:
    """A ground station on loopback: pymavlink with its own MAVLink 2 codec, optionally signing."""

    def __init__(self, url: str, key: bytes | None = None, system_id: int = 255) -> None:
        self.conn = mavutil.mavlink_connection(url, source_system=system_id, source_component=190)
        self.mav = mavlink.MAVLink(self.conn, system_id, 190)
        self.conn.mav = self.mav
        if key is not None:
            self.conn.setup_signing(key, sign_outgoing=True, link_id=7)
        self.parser = mavlink.MAVLink(None)
        self.parser.robust_parsing = True
        self.parser.signing = self.mav.signing  # verifies what the rover signs
        self.seen: list[mavlink.MAVLink_message] = []

    def poll(self) -> None:
        data = self.conn.recv()
        while data:
            for msg in self.parser.parse_buffer(data) or []:
                if msg.get_type() != "BAD_DATA":
                    self.seen.append(msg)
            data = self.conn.recv()

    def take(
        self, kind: str, pred: Callable[[mavlink.MAVLink_message], bool] = lambda m: True
    ) -> mavlink.MAVLink_message | None:
        """The first ``kind`` message seen so far matching ``pred``, consumed; others stay."""
        self.poll()
        for i, msg in enumerate(self.seen):
            if msg.get_type() == kind and pred(msg):
                del self.seen[i]
                return msg
        return None

    def wait(
        self, kind: str, pred: Callable[[mavlink.MAVLink_message], bool] = lambda m: True
    ) -> mavlink.MAVLink_message:
        return wait_until(
            lambda: self.take(kind, pred),
            what=f"a {kind} that matches",
            interval=0.005,
        )

    def close(self) -> None:
        self.conn.close()


#: pymavlink's signing clock: 10 us units since 2015-01-01.
SIGNING_EPOCH_S = 1420070400


class Signer:
    """Packs messages as a ground station holding ``key`` sends them; its timestamp is settable.

    ``timestamp`` (10 us units) defaults to now on pymavlink's signing clock, as a real
    ground station's first packet would carry; each packet moves it on by one.
    """

    def __init__(
        self,
        key: bytes,
        *,
        system_id: int = 255,
        component_id: int = 190,
        link_id: int = 7,
        timestamp: int | None = None,
    ) -> None:
        self.mav = mavlink.MAVLink(None, system_id, component_id)
        signing = self.mav.signing
        signing.secret_key = key
        signing.sign_outgoing = True
        signing.link_id = link_id
        signing.timestamp = (
            int((time.time() - SIGNING_EPOCH_S) * 100_000) if timestamp is None else timestamp
        )

    def pack(self, msg: mavlink.MAVLink_message) -> bytes:
        return bytes(msg.pack(self.mav))


def deliver(link: GcsLink, data: bytes) -> list[mavlink.MAVLink_message]:
    """What the link's thread does with one datagram: parse it, dispatch what is usable."""
    msgs = link.transport.feed(data)
    for msg in msgs:
        link._dispatch(msg)
    return msgs
