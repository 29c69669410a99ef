"""systemd's notification protocol: READY and WATCHDOG datagrams to ``$NOTIFY_SOCKET``.

The rover's service (``rover-fw install``) is ``Type=notify`` with ``WatchdogSec=``:
systemd counts the firmware as started on ``READY=1`` and kills and restarts it when
the control loop stops sending ``WATCHDOG=1``. The protocol is one datagram per
message on an ``AF_UNIX`` socket named by ``$NOTIFY_SOCKET`` (a path, or an abstract
name written with a leading ``@``), as in sd_notify(3). Outside systemd (the laptop,
the simulation, the tests) there is no such socket and every call does nothing.
Sending never blocks and never raises: a lost datagram must not stop the control loop.
"""

from __future__ import annotations

import logging
import os
import socket
import time
from collections.abc import Callable, Mapping

log = logging.getLogger(__name__)


class SystemdNotifier:
    """Tells systemd the firmware is up, then that its control loop is alive."""

    def __init__(
        self,
        address: str | None,
        watchdog_s: float | None = None,
        monotonic: Callable[[], float] = time.monotonic,
    ) -> None:
        self.address = "\0" + address[1:] if address and address.startswith("@") else address
        self.watchdog_s = watchdog_s
        self.sent = 0
        self.failed = 0
        self._monotonic = monotonic
        self._ready = False
        self._next_ping = -float("inf")
        self._socket: socket.socket | None = None

    @classmethod
    def from_environment(cls, environ: Mapping[str, str] | None = None) -> SystemdNotifier:
        """The notifier systemd's environment asks for (``NOTIFY_SOCKET``, ``WATCHDOG_USEC``)."""
        env = os.environ if environ is None else environ
        usec = env.get("WATCHDOG_USEC", "")
        for_us = env.get("WATCHDOG_PID", str(os.getpid())) == str(os.getpid())
        watchdog = int(usec) / 1e6 if usec.isdigit() and int(usec) > 0 and for_us else None
        return cls(env.get("NOTIFY_SOCKET") or None, watchdog)

    @property
    def enabled(self) -> bool:
        return self.address is not None

    def alive(self) -> None:
        """Once per control tick: ``READY=1`` the first time, then ``WATCHDOG=1`` every half
        watchdog period (sd_watchdog_enabled(3) advises pinging at half the interval)."""
        if not self.enabled:
            return
        if not self._ready:
            self._ready = self.notify("READY=1")
        if self.watchdog_s is None:
            return
        now = self._monotonic()
        if now >= self._next_ping and self.notify("WATCHDOG=1"):
            self._next_ping = now + self.watchdog_s / 2

    def stopping(self) -> None:
        """``STOPPING=1``: the firmware shuts down on purpose (no watchdog restart meanwhile)."""
        if self.enabled:
            self.notify("STOPPING=1")

    def notify(self, message: str) -> bool:
        """Send one datagram; False (counted, logged once) when it could not be sent."""
        if self.address is None:
            return False
        try:
            if self._socket is None:
                self._socket = socket.socket(
                    socket.AF_UNIX, socket.SOCK_DGRAM | socket.SOCK_CLOEXEC
                )
                self._socket.setblocking(False)
            self._socket.sendto(message.encode("utf-8"), self.address)
        except OSError as exc:
            self.failed += 1
            if self.failed == 1:
                log.warning("systemd notification %r to %r failed: %s", message, self.address, exc)
            return False
        self.sent += 1
        return True

    def close(self) -> None:
        sock, self._socket = self._socket, None
        if sock is not None:
            sock.close()
