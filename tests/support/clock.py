"""A clock the test moves by hand, so timeouts and rates are checked without sleeping."""

from __future__ import annotations

from hal.interfaces import Clock


class ManualClock(Clock):
    """``hal.interfaces.Clock`` whose time is ``t``; only the test (or ``sleep``) moves it.

    Also callable, so it stands in for a ``monotonic`` function (CAN link backoff,
    teleop session). ``step`` > 0 advances time by that much on every read, for code
    that needs strictly increasing stamps (the recorder's log times).
    """

    def __init__(self, start: float = 0.0, step: float = 0.0) -> None:
        self.t = float(start)
        self.step = float(step)

    def now(self) -> float:
        self.t += self.step
        return self.t

    def __call__(self) -> float:
        return self.now()

    def sleep(self, seconds: float) -> None:
        """Time passes at once; rounded to 1 ns so 0.1 s ticks stay on round numbers."""
        self.advance(seconds)

    def advance(self, seconds: float) -> float:
        """Move time on by ``seconds`` (a negative wait is no wait, as for a real sleep)."""
        self.t = round(self.t + max(seconds, 0.0), 9)
        return self.t
