"""Trap detection: the rover is not getting anywhere (paper: "Trap Detection").

Two rules, either fires: (a) the odometry distance grew by less than
``min_distance_m`` over the last ``window_s`` seconds, (b) the supervisor's
proximity halt has been asserted without a break for ``halt_timeout_s``. Rule (a)
needs a full window of history, so a fresh start is never a trap.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

from rover_fw.config.schema import Trap


@dataclass(frozen=True)
class TrapVerdict:
    rule: str  # "distance" or "halt"
    reason: str


class TrapDetector:
    """Fed every control tick with the time, the odometry distance and the halt flag."""

    def __init__(self, settings: Trap) -> None:
        self.settings = settings
        self._history: deque[tuple[float, float]] = deque()
        self._halt_since: float | None = None

    def reset(self, now: float, distance: float) -> None:
        """Forget the past: called when a behaviour starts that is expected to move."""
        self._history.clear()
        self._history.append((now, distance))
        self._halt_since = None

    def update(self, now: float, distance: float, halted: bool) -> TrapVerdict | None:
        s = self.settings
        if not self._history:
            self.reset(now, distance)
        self._history.append((now, distance))
        if halted:
            if self._halt_since is None:
                self._halt_since = now
            held = now - self._halt_since
            if held >= s.halt_timeout_s:
                return TrapVerdict("halt", f"proximity halt asserted for {held:.1f} s")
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
