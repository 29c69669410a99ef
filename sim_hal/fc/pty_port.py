"""The vehicle end of a serial MAVLink link: a pymavlink port on a pty master.

The driver opens the pty's slave path exactly like the rover's /dev/ttyACM0. The
master is non-blocking: with nobody reading, bytes are dropped like on a UART.
"""

from __future__ import annotations

import contextlib
import errno
import os
import tty

from drivers.fc.mavlink2 import mavutil


class PtyMavlinkPort(mavutil.mavfile):
    """A ``mavutil.mavfile`` whose bytes travel through a fresh pseudo-terminal."""

    def __init__(self, source_system: int, source_component: int) -> None:
        master, slave = os.openpty()
        tty.setraw(slave)  # no echo, no line buffering: a byte pipe like a UART
        os.set_blocking(master, False)
        self._slave = slave  # held open so the master never sees a hang-up
        self.device = os.ttyname(slave)
        self.dropped = 0
        super().__init__(
            master,
            self.device,
            source_system=source_system,
            source_component=source_component,
            input=False,
        )

    def recv(self, n: int | None = None) -> bytes:
        try:
            return os.read(self.fd, n or 4096)
        except BlockingIOError:
            return b""
        except OSError as exc:
            if exc.errno == errno.EIO:  # no process has the slave open right now
                return b""
            raise

    def write(self, buf: bytes) -> int:
        try:
            return os.write(self.fd, bytes(buf))
        except BlockingIOError:
            self.dropped += len(buf)
            return 0

    def close(self) -> None:
        for fd in (self.fd, self._slave):
            with contextlib.suppress(OSError):
                os.close(fd)
