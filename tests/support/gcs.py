"""The firmware as a ground station sees it: a state its requests change, telemetry it reads."""

from __future__ import annotations

import threading
from dataclasses import dataclass, field, replace

from hal.types import MotionCommand
from rover_fw.runtime.gcs.link import GcsCallbacks
from rover_fw.runtime.gcs.modes import GcsMode
from rover_fw.runtime.gcs.snapshot import TelemetrySnapshot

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
