"""Trap detection: the rover is not getting anywhere (paper: "Trap Detection").

Three rules, any fires: (a) the odometry distance grew by less than
``min_distance_m`` over the last ``window_s`` seconds, (b) the supervisor's
proximity halt has been asserted without a break for ``halt_timeout_s``, (c) the
supervisor halted ``max_halts`` times within the last ``window_s``. Rule (a) needs a
full window of history, so a fresh start is never a trap.

Rule (c) exists because the mission commands zero while halted: the kill-switch then
sees no motion into the obstacle and clears after ``supervisor.resume_clear_s``, the
rover drives on and is halted again. Such a rover bumps against the same obstacle
without ever holding one halt for ``halt_timeout_s``; counting the halts catches it in
about a second instead of the five the distance rule needs.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

from statemachine.settings import Trap


@dataclass(frozen=True)
class TrapVerdict:
    rule: str  # "distance", "halt" or "halts"
    reason: str


class TrapDetector:
    """Fed every control tick with the time, the odometry distance and the halt flag."""

    def __init__(self, settings: Trap) -> None:
        self.settings = settings
        self._history: deque[tuple[float, float]] = deque()
        self._halt_since: float | None = None
        self._halt_starts: deque[float] = deque()  # when each halt of the window began

    def reset(self, now: float, distance: float) -> None:
        """Forget the past: called when a behaviour starts that is expected to move."""
        self._history.clear()
        self._history.append((now, distance))
        self._halt_since = None
        self._halt_starts.clear()

    def update(self, now: float, distance: float, halted: bool) -> TrapVerdict | None:
        s = self.settings
        if not self._history:
            self.reset(now, distance)
        self._history.append((now, distance))
        while self._halt_starts and self._halt_starts[0] < now - s.window_s:
            self._halt_starts.popleft()
        if halted:
            if self._halt_since is None:
                self._halt_since = now
                self._halt_starts.append(now)
            held = now - self._halt_since
            if held >= s.halt_timeout_s:
                return TrapVerdict("halt", f"proximity halt asserted for {held:.1f} s")
            if s.max_halts and len(self._halt_starts) >= s.max_halts:
                return TrapVerdict(
                    "halts",
                    f"halted {len(self._halt_starts)} times in the last {s.window_s:.1f} s "
                    f"(max_halts {s.max_halts})",
                )
        else:
            self._halt_since = None
        # keep exactly one sample at or before the window start, as the reference point
        while len(self._history) >= 2 and self._history[1][0] <= now - s.window_s:
            self._history.popleft()
        t0, d0 = self._history[0]
        if now - t0 >= s.window_s:
            moved = distance - d0
            if moved < s.min_distance_m:
                return TrapVerdict(
                    "distance",
                    f"travelled {moved:.3f} m in the last {now - t0:.1f} s "
                    f"(< {s.min_distance_m} m in {s.window_s} s)",
                )
        return None
