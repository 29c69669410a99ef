"""Emergency stop from teleop or the ground station: latched until an explicit reset."""

from __future__ import annotations

from rover_fw.runtime.failsafes.base import Failsafe, Finding, Observation, ResumeRule


class EStop(Failsafe):
    name = "estop"
    rule = ResumeRule.LATCHED

    def __init__(self) -> None:
        self._engaged: tuple[str, str, float] | None = None

    @property
    def engaged(self) -> bool:
        return self._engaged is not None

    def engage(self, source: str, reason: str, now: float) -> None:
        if self._engaged is None:
            self._engaged = (source, reason, now)

    def check(self, obs: Observation) -> Finding | None:
        if self._engaged is None:
            return None
        source, reason, when = self._engaged
        text = f"e-stop from {source}" + (f": {reason}" if reason else "")
        return Finding(text, {"source": source, "at": when})

    def reset(self, obs: Observation | None) -> None:
        self._engaged = None
