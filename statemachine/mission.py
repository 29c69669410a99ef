"""The mission: the state machine composed with one mode per state (:mod:`statemachine.modes`).

The runtime calls :meth:`Mission.step` once per control tick with the newest
perception (or ``None`` when no new frame was decided on), the odometry pose,
the FC attitude, the supervisor's halt flag and the forward range; it returns
the :class:`hal.types.MotionCommand` to hand to the kinematics. Operator and
ground-station requests go through the explicit triggers (``start``, ``halt``,
``resume``, ``manual``, ``release_manual``, ``reset``). Nothing here blocks,
sleeps or raises on bad input: bad grids and poses are counted in ``health``
and ignored, illegal triggers are refused and recorded.

What applies to every state stays here: input checks, the heading and distance
fusion, the mission limits and the supervisor halt of a moving state. The rest is
the current state's mode; the table's callbacks call ``exit`` and ``enter`` on the
modes a transition leaves and begins.
"""

from __future__ import annotations

import logging
import math
from collections import deque
from collections.abc import Callable
from dataclasses import replace

from transitions import EventData

from hal.interfaces import Clock, DeviceHealth
from hal.kinematics import Drive
from hal.perception import Perception
from hal.types import Attitude, MotionCommand, Pose
from statemachine.ablation import fix_familiarity
from statemachine.backup import BackUp
from statemachine.blank_walls import distrust_blank_columns
from statemachine.heading import HeadingHold
from statemachine.limiter import CommandLimiter
from statemachine.look_around import LookAroundResult, LookAroundScan
from statemachine.machine import MissionMachine, Refusal, TransitionRecord
from statemachine.mixer import MotionMixer
from statemachine.modes import (
    OPERATOR,
    SUPERVISOR,
    Change,
    HaltedMode,
    LookAroundMode,
    ManualMode,
    Mode,
    NavigateMode,
    StoppedMode,
    TargetLockMode,
    Tick,
    TrappedMode,
)
from statemachine.settings import MissionConfig
from statemachine.table import (
    DONE,
    DRIVING,
    FAILED,
    HALTED,
    IDLE,
    LOOK_AROUND,
    MANUAL,
    MOVING,
    NAVIGATE,
    TARGET_LOCK,
    TRAPPED,
)
from statemachine.target_lock import TargetLockBehaviour, TargetSighting
from statemachine.trail import Trail
from statemachine.trap import TrapDetector
from statemachine.validate import attitude_problem, perception_problem, pose_problem

log = logging.getLogger(__name__)


class Mission:
    """One rover's mission logic; pure, clocked by ``clock`` or by the ``now`` passed in."""

    def __init__(
        self,
        config: MissionConfig,
        clock: Clock | None = None,
        listener: Callable[[TransitionRecord], None] | None = None,
        on_look_around: Callable[[LookAroundResult], None] | None = None,
    ) -> None:
        self.config = config
        self.clock = clock
        self.on_look_around = on_look_around
        self.health = DeviceHealth()
        self.drive = Drive(config.geometry)
        self.limiter = CommandLimiter(self.drive, config.limits)
        hfov = math.radians(config.geometry.camera_hfov_deg)
        top = self.limiter.capped_rim_speed
        tl, la = config.target_lock, config.look_around
        self.mixer = MotionMixer(config.mixer, config.geometry, config.mixer.speed_fraction * top)
        self.trap = TrapDetector(config.trap)
        self.backup = BackUp(config.trap)
        self.trail = Trail(config.trail)
        self.scan = LookAroundScan(
            la, hfov, config.mixer.row_decay, tl.detect_threshold, self.trail
        )
        self.lock = TargetLockBehaviour(tl, hfov, tl.approach_speed_fraction * top)
        self.sighting = TargetSighting(tl.detect_threshold, tl.detect_frames)
        self.heading_hold = HeadingHold(math.radians(la.heading_tolerance_deg), la.heading_gain)
        self.look_arounds: deque[LookAroundResult] = deque(maxlen=100)
        self.outcome: str | None = None
        self.last_command = MotionCommand()
        self._machine = MissionMachine(self._callbacks(), listener)
        fire = self._machine.fire
        omni = config.geometry.drive == "omni_x"
        self._halted = HaltedMode(self.trap, fire)
        self._trapped = TrappedMode(config.trap, self.backup, omni, fire)
        self._navigate = NavigateMode(
            self.mixer,
            self.heading_hold,
            turn_timeout_s=la.timeout_s,
            sighting=self.sighting,
            trap=self.trap,
            trail=self.trail,
            fire=fire,
        )
        self._manual = ManualMode(config.supervisor.command_timeout_s)
        stopped = StoppedMode()
        self._modes: dict[str, Mode] = {
            IDLE: stopped,
            LOOK_AROUND: LookAroundMode(self.scan, self.sighting, self._publish, fire),
            NAVIGATE: self._navigate,
            TARGET_LOCK: TargetLockMode(self.lock, self.trap, self.trail, fire),
            TRAPPED: self._trapped,
            HALTED: self._halted,
            MANUAL: self._manual,
            DONE: stopped,
            FAILED: stopped,
        }
        # the fused inputs every mode sees
        self._started_at: float | None = None
        self._start_distance: float | None = None
        self._heading: float | None = None
        self._heading_stamp = 0.0
        self._distance: float | None = None
        self._supervisor_halt = False
        self._proximity_halt = False
        self._perception_at: float | None = None

    # ------------------------------------------------------------------ read-outs
    @property
    def state(self) -> str:
        return self._machine.state

    @property
    def last_transition(self) -> TransitionRecord | None:
        return self._machine.last_transition

    @property
    def history(self) -> list[TransitionRecord]:
        return list(self._machine.history)

    @property
    def refusals(self) -> list[Refusal]:
        return list(self._machine.refusals)

    @property
    def last_look_around(self) -> LookAroundResult | None:
        return self.look_arounds[-1] if self.look_arounds else None

    @property
    def halted_from(self) -> str | None:
        return self._halted.interrupted

    @property
    def heading_goal(self) -> float | None:
        return self._navigate.heading_goal

    def mission_time(self, now: float | None = None) -> float:
        return 0.0 if self._started_at is None else self._now(now) - self._started_at

    def mission_distance(self) -> float:
        if self._distance is None or self._start_distance is None:
            return 0.0
        return self._distance - self._start_distance

    # ------------------------------------------------------------------ triggers
    def start(self, now: float | None = None) -> bool:
        return self._machine.fire("start", self._now(now), "start requested")

    def halt(self, reason: str, now: float | None = None) -> bool:
        """Operator/GCS halt: latches until :meth:`resume`."""
        return self._machine.fire("halt", self._now(now), reason, by=OPERATOR)

    def resume(self, now: float | None = None) -> bool:
        """Clear the operator halt; refused while the supervisor still halts."""
        return self._machine.fire("resume", self._now(now), "resume requested", by=OPERATOR)

    def manual(self, now: float | None = None) -> bool:
        return self._machine.fire("manual", self._now(now), "manual control requested")

    def release_manual(self, now: float | None = None) -> bool:
        return self._machine.fire("release_manual", self._now(now), "manual control released")

    def reset(self, now: float | None = None) -> bool:
        return self._machine.fire("reset", self._now(now), "reset requested")

    def manual_command(self, command: MotionCommand, now: float | None = None) -> bool:
        """The operator's velocity while in manual; refused (False) in any other state."""
        if self.state != MANUAL:
            self.health.error("manual_refused", f"manual command in state {self.state}")
            return False
        self._manual.command(command, self._now(now))
        return True

    # ------------------------------------------------------------------ the tick
    def step(
        self,
        perception: Perception | None,
        pose: Pose | None,
        attitude: Attitude | None,
        halted: bool,
        *,
        forward_range: float | None = None,
        now: float | None = None,
        proximity: bool | None = None,
    ) -> MotionCommand:
        """One control tick: update the inputs, run the current state, return its command.

        ``halted`` is the supervisor's halt flag (LiDAR kill-switch or any hold);
        ``proximity`` whether that hold is the kill-switch (None: take every hold for it);
        ``forward_range`` the free distance ahead (m) for the target success rule.
        """
        t = self._now(now)
        self._supervisor_halt = bool(halted)
        self._proximity_halt = bool(halted) if proximity is None else bool(proximity)
        self._observe(pose, attitude)
        p = self._accept(perception, t)
        command = self._behave(self._tick(t, p, forward_range))
        source = p.stamp if p is not None else command.source_stamp
        self.last_command = self.limiter.limit(replace(command, stamp=t, source_stamp=source))
        return self.last_command

    def _now(self, now: float | None) -> float:
        if now is not None:
            return float(now)
        if self.clock is None:
            raise ValueError("Mission has no clock: pass now= or construct it with a Clock")
        return self.clock.now()

    def _observe(self, pose: Pose | None, attitude: Attitude | None) -> None:
        problem = None if pose is None else pose_problem(pose)
        if problem:
            self.health.error("bad_pose", problem)
        elif pose is not None:  # None: no odometry this tick, keep the last heading and distance
            self._distance = pose.distance
            if self._start_distance is None and self._started_at is not None:
                self._start_distance = pose.distance
            self._heading, self._heading_stamp = pose.yaw, pose.stamp
            if self._started_at is not None:
                self.trail.add(pose.x, pose.y)
        if attitude is not None:
            problem = attitude_problem(attitude)
            if problem:
                self.health.error("bad_attitude", problem)
            else:  # the FC heading wins over odometry yaw
                self._heading, self._heading_stamp = attitude.yaw, attitude.stamp

    def _accept(self, perception: Perception | None, now: float) -> Perception | None:
        if perception is None:
            return None
        try:
            problem = perception_problem(perception)
        except (TypeError, ValueError) as exc:
            problem = f"unreadable perception: {exc}"
        if problem:
            self.health.error("bad_perception", problem)
            log.warning("perception ignored: %s", problem)
            return None
        self.health.count("perception")
        self._perception_at = now
        seen = distrust_blank_columns(perception, self.config.blank_walls.column_std)
        return fix_familiarity(seen, self.config.ablation.familiarity_fixed)

    def _tick(
        self, now: float, perception: Perception | None = None, forward_range: float | None = None
    ) -> Tick:
        """What the modes see at ``now``; triggers from outside a step see no new frame."""
        stale = self.config.mixer.stale_perception_s
        return Tick(
            now=now,
            perception=perception,
            heading=self._heading,
            heading_stamp=self._heading_stamp,
            distance=self._distance or 0.0,
            halted=self._supervisor_halt,
            proximity=self._proximity_halt,
            forward_range=forward_range,
            fresh=self._perception_at is not None and now - self._perception_at <= stale,
        )

    def _behave(self, tick: Tick) -> MotionCommand:
        state = self.state
        if state in (*MOVING, HALTED):
            if self._over_limits(tick.now):
                return MotionCommand()
            if state != HALTED and tick.halted:
                if state in DRIVING:
                    self._trapped.note_blocked(tick.now, self.last_command)
                    if tick.proximity and tick.heading is not None:
                        self.trail.block(tick.heading, self.last_command.vx, self.last_command.vy)
                elif state == TRAPPED and tick.proximity:  # the back-up ran into something
                    self.backup.block()
                self._machine.fire("halt", tick.now, "supervisor halt asserted", by=SUPERVISOR)
                return MotionCommand()
        return self._modes[state].step(tick)

    def _over_limits(self, now: float) -> bool:
        limits = self.config.limits
        elapsed, travelled = self.mission_time(now), self.mission_distance()
        if travelled > limits.distance_limit_m:
            reason = f"distance {travelled:.1f} m over the limit {limits.distance_limit_m} m"
        elif elapsed > limits.time_limit_s:
            reason = f"mission time {elapsed:.0f} s over the limit {limits.time_limit_s} s"
        else:
            return False
        return self._machine.fire("fail", now, reason)

    def _publish(self, result: LookAroundResult) -> None:
        self.look_arounds.append(result)
        if self.on_look_around is not None:
            self.on_look_around(result)

    # ------------------------------------------------------------------ guards and callbacks
    def _callbacks(self) -> dict[str, Callable[[EventData], object]]:
        return {
            "look_around_enabled": lambda _ev: self.config.ablation.look_around,
            "halted_while_driving": lambda _ev: self._halted.holds_drive,
            "returns_here": lambda ev: ev.transition.dest == self._halted.interrupted,
            "halt_clear": lambda _ev: self._halted.clear(self._supervisor_halt),
            "begin_mission": self._begin_mission,
            "finish_mission": self._finish_mission,
            "begin_look_around": self._switch,
            "begin_navigate": self._switch,
            "begin_target_lock": self._switch,
            "begin_trapped": self._switch,
            "begin_manual": self._take_over,
            "end_manual": self._switch,
            # a halt suspends the moving mode and resume continues it: only halted enters, exits
            "remember_halt": self._hold,
            "release_halt": lambda ev: self._halted.release(ev.kwargs.get("by", "")),
            "end_halt": lambda ev: self._halted.exit(*self._change(ev)),
        }

    def _change(self, ev: EventData) -> tuple[Tick, Change]:
        """The tick at the event's time and the transition, as the modes take them."""
        kwargs, source = ev.kwargs, ev.transition.source
        change = Change(
            trigger=ev.event.name,
            source=source,
            dest=ev.transition.dest or source,
            by=kwargs.get("by", ""),
            goal=kwargs.get("goal"),
            trap_heading=kwargs.get("trap_heading"),
        )
        return self._tick(float(kwargs["now"])), change

    def _switch(self, ev: EventData) -> None:
        """The mode left ends and the mode entered begins afresh.

        A trap while approaching the target (straight from target lock, or from a halt
        that interrupted it) holds off the next lock for ``target_lock.retry_after_trap_s``,
        so the recovery look-around turns its full circle and navigate can take the rover
        elsewhere, instead of locking on again at once and driving into the same corner.
        """
        tick, change = self._change(ev)
        approaching = change.source == TARGET_LOCK or (
            change.source == HALTED and self._halted.interrupted == TARGET_LOCK
        )
        self._modes[change.source].exit(tick, change)
        self._modes[change.dest].enter(tick, change)
        if change.dest == TRAPPED and approaching:
            self.sighting.hold_off(tick.now + self.config.target_lock.retry_after_trap_s)

    def _hold(self, ev: EventData) -> None:
        tick, change = self._change(ev)
        if change.source == HALTED:  # internal: a second halt cause while halted
            self._halted.latch(change.by)
        else:
            self._halted.enter(tick, change)

    def _take_over(self, ev: EventData) -> None:
        """Manual control forgets any halt, from whichever state it takes over."""
        self._halted.forget()
        self._switch(ev)

    def _begin_mission(self, ev: EventData) -> None:
        self._started_at = float(ev.kwargs["now"])
        self._start_distance = self._distance
        self.outcome = None
        self.look_arounds.clear()
        self.trail.reset()
        self._halted.forget()
        self._trapped.forget()
        self.sighting.hold_off(-math.inf)  # no hold from the last mission's traps

    def _finish_mission(self, ev: EventData) -> None:
        self.outcome = f"{ev.transition.dest}: {ev.kwargs.get('reason', '')}"
        self._switch(ev)
