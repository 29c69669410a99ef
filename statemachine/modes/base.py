"""The one interface every mode (state behaviour) implements, and what a tick hands it.

:class:`statemachine.mission.Mission` validates the inputs once per tick and hands the
current mode a :class:`Tick`; the mode returns its :class:`MotionCommand` and fires the
triggers that leave it through the injected :class:`Fire`. On a transition the mission
calls ``exit`` on the mode left and ``enter`` on the mode entered, with the
:class:`Change` (``reset``, between two stopped states, needs neither). A halt only
suspends the moving mode it interrupts: that mode is not exited on ``halt`` and not
entered again on ``resume``, so it carries on where it stopped.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, Protocol

from hal.perception import Perception
from hal.types import MotionCommand

#: Who asked for a halt or a resume (the ``by`` of a :class:`Change`).
OPERATOR = "operator"
SUPERVISOR = "supervisor"


@dataclass(frozen=True)
class Tick:
    """One control tick's inputs, checked and fused, so no mode validates or fuses them again."""

    now: float
    perception: Perception | None = None  # a new valid frame (ablation applied), else None
    heading: float | None = None  # FC heading, else odometry yaw; None until either arrived
    heading_stamp: float = 0.0
    distance: float = 0.0  # odometry distance travelled, m
    halted: bool = False  # the supervisor's halt flag
    proximity: bool = True  # that halt is (or includes) the LiDAR kill-switch; unknown: True
    forward_range: float | None = None  # LiDAR range straight ahead, m
    fresh: bool = False  # a valid frame arrived within mixer.stale_perception_s


@dataclass(frozen=True)
class Change:
    """The transition that leaves or enters a mode, with what its trigger carried."""

    trigger: str
    source: str
    dest: str  # equals source for the internal halt
    by: str = ""  # halt, resume: OPERATOR or SUPERVISOR
    goal: float | None = None  # scan_done: the heading navigate turns to first (C0)
    trap_heading: float | None = None  # recover: the heading the rover was trapped at


class Fire(Protocol):
    """Fires a trigger (:meth:`statemachine.machine.MissionMachine.fire`); True when taken."""

    def __call__(self, trigger: str, now: float, reason: str = "", **kwargs: Any) -> bool: ...


class Mode(ABC):
    """One state's behaviour; enter and exit default to no-ops, as most modes keep nothing."""

    def enter(self, tick: Tick, change: Change) -> None:  # noqa: B027  (optional hook)
        """The mode begins afresh."""

    @abstractmethod
    def step(self, tick: Tick) -> MotionCommand:
        """The command for this tick (the mission limits and stamps it)."""

    def exit(self, tick: Tick, change: Change) -> None:  # noqa: B027  (optional hook)
        """The mode ends."""
