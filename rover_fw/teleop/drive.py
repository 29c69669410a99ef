"""Key presses -> MANUAL_CONTROL axes, with a per-axis deadman and speed steps.

A terminal reports key presses (and auto-repeats), never releases, so an axis
holds its value for ``deadman_s`` after the last press of its key: holding a
key keeps it alive through auto-repeat, letting go stops that axis within the
deadman. No key at all for ``deadman_s`` means every axis is zero.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

from rover_fw.runtime.gcs.manual import AXIS_FULL

#: key -> (axis, sign): x forward, y right, r clockwise (MANUAL_CONTROL conventions)
AXIS_KEYS: dict[str, tuple[str, int]] = {
    "w": ("x", 1),
    "s": ("x", -1),
    "d": ("y", 1),
    "a": ("y", -1),
    "e": ("r", 1),
    "q": ("r", -1),
}
SPEED_STEPS: tuple[float, ...] = tuple(round(0.1 * i, 1) for i in range(1, 11))
DEFAULT_SPEED = 0.3


class Action(StrEnum):
    """What a key asked for, for the session to act on."""

    NONE = "none"
    DRIVE = "drive"
    SPEED = "speed"
    STOP = "stop"
    ESTOP = "estop"
    MANUAL = "manual"
    HOLD = "hold"
    QUIT = "quit"


KEY_ACTIONS: dict[str, Action] = {
    "+": Action.SPEED,
    "=": Action.SPEED,
    "-": Action.SPEED,
    "_": Action.SPEED,
    " ": Action.ESTOP,
    "x": Action.STOP,
    "m": Action.MANUAL,
    "h": Action.HOLD,
    "Q": Action.QUIT,
    "\x03": Action.QUIT,  # Ctrl-C when the terminal delivers it as a byte
    "\x04": Action.QUIT,  # Ctrl-D
}
HELP = (
    "w/s forward/back  a/d strafe left/right  q/e yaw left/right  +/- speed  "
    "space E-STOP  x stop  m manual  h hold  Q quit"
)


@dataclass
class _Axis:
    sign: int = 0
    pressed_at: float = float("-inf")


class DriveKeys:
    """The operator's stick: axes from recent key presses, zero after the deadman."""

    def __init__(self, deadman_s: float = 0.5, speed: float = DEFAULT_SPEED) -> None:
        if speed not in SPEED_STEPS:
            raise ValueError(f"speed {speed} is not one of the steps {SPEED_STEPS}")
        self.deadman_s = deadman_s
        self.speed = speed
        self.estopped = False
        self._axes = {name: _Axis() for name in ("x", "y", "r")}

    def press(self, key: str, now: float) -> Action:
        """Apply one key; returns what the session must do beyond the axes."""
        if key in AXIS_KEYS:
            if self.estopped:
                return Action.NONE  # latched until manual mode is asked for again
            name, sign = AXIS_KEYS[key]
            self._axes[name] = _Axis(sign, now)
            return Action.DRIVE
        action = KEY_ACTIONS.get(key, Action.NONE)
        if action is Action.SPEED:
            self.step_speed(1 if key in "+=" else -1)
        elif action in (Action.STOP, Action.HOLD):
            self.stop()
        elif action is Action.ESTOP:
            self.stop()
            self.estopped = True
        elif action is Action.MANUAL:
            self.estopped = False
        return action

    def step_speed(self, direction: int) -> None:
        i = SPEED_STEPS.index(self.speed) + direction
        self.speed = SPEED_STEPS[max(0, min(len(SPEED_STEPS) - 1, i))]

    def stop(self) -> None:
        for axis in self._axes.values():
            axis.sign = 0

    def axes(self, now: float) -> tuple[int, int, int]:
        """MANUAL_CONTROL (x, y, r) now; an axis not pressed within the deadman is zero."""
        if self.estopped:
            return (0, 0, 0)
        value = round(self.speed * AXIS_FULL)

        def one(name: str) -> int:
            axis = self._axes[name]
            return axis.sign * value if now - axis.pressed_at <= self.deadman_s else 0

        return (one("x"), one("y"), one("r"))
