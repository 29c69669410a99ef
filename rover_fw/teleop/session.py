"""The teleop loop: keys in, MANUAL_CONTROL out at a steady rate, the screen refreshed.

Single-threaded around one ``select`` on the keyboard and the link, so the
sending rate, the deadman and the screen never race each other.
"""

from __future__ import annotations

import os
import select
import time
from collections.abc import Callable

from rich.console import Console
from rich.live import Live

from rover_fw.runtime.gcs.modes import GcsMode
from rover_fw.teleop.client import TeleopClient
from rover_fw.teleop.drive import Action, DriveKeys
from rover_fw.teleop.screen import render
from statemachine.table import MANUAL

HEARTBEAT_PERIOD_S = 1.0
MODE_RETRY_S = 1.0
SCREEN_PERIOD_S = 0.1
ZEROS_ON_EXIT = 3  # a few zeros on the way out, in case one is lost


class TeleopSession:
    """One operator driving one rover until quit (or ``max_time_s``)."""

    def __init__(
        self,
        client: TeleopClient,
        keys: DriveKeys,
        *,
        url: str,
        rate_hz: float = 20.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.client = client
        self.keys = keys
        self.url = url
        self.period = 1.0 / rate_hz
        self.clock = clock
        self.want_manual = True  # ask for manual mode first
        self.note = ""
        self._next_send = self._next_heartbeat = self._next_mode = clock()
        self._quit = False

    # --- inputs -----------------------------------------------------------------------------

    def on_keys(self, data: bytes) -> None:
        now = self.clock()
        for key in data.decode("utf-8", errors="ignore"):
            action = self.keys.press(key, now)
            if action is Action.ESTOP:
                self.want_manual = False
                self.client.estop()
                self.note = "E-STOP sent"
            elif action is Action.MANUAL:
                self.want_manual = True
                self._next_mode = now
                self.note = "asking for manual mode"
            elif action is Action.HOLD:
                self.want_manual = False
                self.client.request_mode(GcsMode.HOLD)
                self.note = "asking for hold"
            elif action is Action.QUIT:
                self._quit = True
            if action in (Action.DRIVE, Action.STOP, Action.ESTOP):
                self._next_send = now  # send the change right away

    # --- periodic ---------------------------------------------------------------------------

    def tick(self) -> None:
        now = self.clock()
        if now >= self._next_heartbeat:
            self._next_heartbeat = now + HEARTBEAT_PERIOD_S
            self.client.send_heartbeat()
        self._serve_mode_request(now)
        if now >= self._next_send:
            self._next_send = now + self.period
            if self.client.view.state == MANUAL:
                self.client.send_manual(*self.keys.axes(now))

    def _serve_mode_request(self, now: float) -> None:
        answer = self.client.mode_answer
        if answer is not None and answer[0] is GcsMode.MANUAL:
            self.client.mode_answer = None
            if answer[1] != 0:
                self.want_manual = False
                self.note = "the rover refused manual mode (m to ask again)"
        if not self.want_manual or self.client.view.state == MANUAL:
            return
        if now >= self._next_mode and self.client.request_mode(GcsMode.MANUAL):
            self._next_mode = now + MODE_RETRY_S

    def screen(self) -> object:
        now = self.clock()
        return render(
            self.client.view,
            url=self.url,
            heartbeat_age=self.client.heartbeat_age(),
            axes=self.keys.axes(now),
            speed=self.keys.speed,
            estopped=self.keys.estopped,
            note=self.note,
        )

    # --- the loop ---------------------------------------------------------------------------

    def run(self, key_fd: int, console: Console, max_time_s: float | None = None) -> None:
        """Drive until Q, Ctrl-C, end of input or ``max_time_s``; zeros the rover on the way out."""
        end = None if max_time_s is None else self.clock() + max_time_s
        next_screen = self.clock()
        try:
            with Live(self.screen(), console=console, auto_refresh=False) as live:
                while not self._quit and (end is None or self.clock() < end):
                    now = self.clock()
                    wait = max(0.0, min(self._next_send, next_screen, now + 0.05) - now)
                    ready, _, _ = select.select([key_fd, self.client.fileno()], [], [], wait)
                    if key_fd in ready:
                        data = os.read(key_fd, 64)
                        if not data:
                            break  # the terminal went away
                        self.on_keys(data)
                    if self.client.fileno() in ready:
                        self.client.receive(0.0)
                    self.tick()
                    if self.clock() >= next_screen:
                        next_screen = self.clock() + SCREEN_PERIOD_S
                        live.update(self.screen(), refresh=True)
        finally:
            if self.client.view.state == MANUAL:
                for _ in range(ZEROS_ON_EXIT):
                    self.client.send_manual(0, 0, 0)
