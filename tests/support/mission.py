"""The mission rig: a real ``Mission`` on a manual clock, fed one control tick at a time.

Every decision-layer test needs the same loop the firmware runs: time moves on by
one control period, the rover moves by the command it was given, then the mission
steps with the new perception, pose and attitude. The rig runs that loop without
threads or sleeps, so a test can script perception, halts and time exactly.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, Literal, Protocol

from hal.perception import Perception
from hal.types import Attitude, MotionCommand, Pose, wrap_angle
from rover_fw.config.schema import RoverConfig
from statemachine.machine import TransitionRecord
from statemachine.mission import Mission
from statemachine.settings import MissionConfig

from .clock import ManualClock
from .grids import perception

FrameSource = Callable[["MissionRig"], Perception | None]
#: What one tick sees: the rig's ``view`` (``"view"``), a source called with the rig, a
#: fixed frame, or ``None`` for "no new frame this tick".
Source = FrameSource | Perception | Literal["view"] | None
Goal = str | Callable[["MissionRig"], bool]


class World(Protocol):
    """Where the rover drives: it keeps the rover's pose and moves it by a command."""

    x: float
    y: float
    yaw: float
    distance: float

    def move(self, command: MotionCommand, dt: float) -> None:
        """Apply ``command`` (body frame) for ``dt`` s."""


class OpenFloor:
    """No walls: heading and distance travelled integrate the command; no position.

    The decision layer reads only heading and distance, so that is all most tests need.
    """

    def __init__(self, yaw: float = 0.0) -> None:
        self.x = self.y = 0.0
        self.yaw = yaw
        self.distance = 0.0

    def move(self, command: MotionCommand, dt: float) -> None:
        self.yaw = wrap_angle(self.yaw + command.yaw_rate * dt)
        self.distance += math.hypot(command.vx, command.vy) * dt


def free_floor(rig: MissionRig) -> Perception:
    """The default view: every tile free floor, no target, stamped now."""
    return perception(rig.t)


class MissionRig:
    """A ``Mission`` with a manual clock and a world that follows its commands.

    ``tick()`` is one control period of ``dt`` s: the clock moves on, the world moves by
    the last command (not while ``halted``: the supervisor stopped the wheels), then the
    mission steps. ``idle_ticks`` are run at once, without frames, as the firmware's
    loop does before the operator starts. Every transition lands in ``records`` and
    every command in ``commands``.
    """

    def __init__(
        self,
        config: MissionConfig | None = None,
        *,
        world: World | None = None,
        view: FrameSource = free_floor,
        dt: float = 0.1,
        start: float = 0.0,
        idle_ticks: int = 1,
        **mission_kwargs: Any,
    ) -> None:
        self.clock = ManualClock(start)
        self.records: list[TransitionRecord] = []
        self.commands: list[MotionCommand] = []
        self.mission = Mission(
            config or RoverConfig(), self.clock, listener=self.records.append, **mission_kwargs
        )
        self.world: World = world if world is not None else OpenFloor()
        self.view = view
        self.dt = dt
        self.halted = False
        for _ in range(idle_ticks):
            self.tick(None)

    # the rover's time, heading and odometry, settable so a test can jump them
    @property
    def t(self) -> float:
        return self.clock.t

    @t.setter
    def t(self, value: float) -> None:
        self.clock.t = value

    @property
    def yaw(self) -> float:
        return self.world.yaw

    @yaw.setter
    def yaw(self, value: float) -> None:
        self.world.yaw = value

    @property
    def distance(self) -> float:
        return self.world.distance

    @distance.setter
    def distance(self, value: float) -> None:
        self.world.distance = value

    @property
    def state(self) -> str:
        return self.mission.state

    def tick(
        self,
        source: Source = "view",
        *,
        halted: bool | None = None,
        move: bool = True,
        forward_range: float | None = None,
        proximity: bool | None = None,
    ) -> MotionCommand:
        """One control period; ``halted`` (default: ``self.halted``) is the supervisor's flag,
        ``proximity`` whether it is the kill-switch (None: every hold is).

        ``move=False`` leaves the rover where it is, as wheels spinning in place would.
        """
        halted = self.halted if halted is None else halted
        command = self.mission.last_command
        self.clock.advance(self.dt)
        if move and not halted:
            self.world.move(command, self.dt)
        if source == "view":
            frame = self.view(self)
        elif callable(source):
            frame = source(self)
        else:
            frame = source
        w, t = self.world, self.t
        yaw = wrap_angle(w.yaw)  # exact for a world that already wraps its heading
        pose = Pose(x=w.x, y=w.y, yaw=yaw, distance=w.distance, stamp=t)
        attitude = Attitude(0.0, 0.0, yaw, command.yaw_rate, t)
        out = self.mission.step(
            frame, pose, attitude, halted, forward_range=forward_range, now=t, proximity=proximity
        )
        self.commands.append(out)
        return out

    def until(
        self,
        goal: Goal,
        source: Source = "view",
        *,
        limit: int = 400,
        seconds: float | None = None,
        **tick_kwargs: Any,
    ) -> None:
        """Tick until ``goal`` (a state, or a predicate of the rig) holds; bounded.

        At most ``limit`` ticks, or ``seconds`` of rig time where given; AssertionError
        with the transitions so far otherwise.
        """
        reached = (lambda rig: rig.state == goal) if isinstance(goal, str) else goal
        ticks = limit if seconds is None else round(seconds / self.dt)
        for _ in range(ticks):
            if reached(self):
                return
            self.tick(source, **tick_kwargs)
        if not reached(self):
            raise AssertionError(
                f"{goal if isinstance(goal, str) else 'goal'} not reached in {ticks} ticks "
                f"({ticks * self.dt:g} s); in {self.state}; {self.mission.history}"
            )

    def last(self) -> TransitionRecord:
        """The newest transition (there must be one)."""
        record = self.mission.last_transition
        assert record is not None, "no transition yet"
        return record

    def triggers(self) -> list[str]:
        """The triggers of the mission so far, in order."""
        return [r.trigger for r in self.mission.history]
