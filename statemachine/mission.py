"""The mission: the state machine plus the behaviours it switches between.

The runtime calls :meth:`Mission.step` once per control tick with the newest
perception (or ``None`` when no new frame was decided on), the odometry pose,
the FC attitude, the supervisor's halt flag and the forward range; it returns
the :class:`hal.types.MotionCommand` to hand to the kinematics. Operator and
ground-station requests go through the explicit triggers (``start``, ``halt``,
``resume``, ``manual``, ``release_manual``, ``reset``). Nothing here blocks,
sleeps or raises on bad input: bad grids and poses are counted in ``health``
and ignored, illegal triggers are refused and recorded.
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
from statemachine.backup import BackUp, away_from
from statemachine.heading import HeadingHold
from statemachine.limiter import CommandLimiter
from statemachine.look_around import LookAroundResult, LookAroundScan
from statemachine.machine import MissionMachine, Refusal, TransitionRecord
from statemachine.mixer import MotionMixer
from statemachine.settings import MissionConfig
from statemachine.table import (
    DONE,
    FAILED,
    HALTED,
    IDLE,
    LOOK_AROUND,
    MANUAL,
    MOVING,
    NAVIGATE,
    TARGET_LOCK,
)
from statemachine.target_lock import TargetLockBehaviour, TargetSighting
from statemachine.trap import TrapDetector
from statemachine.validate import attitude_problem, perception_problem, pose_problem

log = logging.getLogger(__name__)

OPERATOR = "operator"
SUPERVISOR = "supervisor"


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
        self.mixer = MotionMixer(config.mixer, config.geometry, config.mixer.speed_fraction * top)
        self.trap = TrapDetector(config.trap)
        self.backup = BackUp(config.trap)
        self._omni = config.geometry.drive == "omni_x"
        tl = config.target_lock
        self.scan = LookAroundScan(
            config.look_around, hfov, config.mixer.row_decay, tl.detect_threshold
        )
        self.lock = TargetLockBehaviour(tl, hfov, tl.approach_speed_fraction * top)
        self.sighting = TargetSighting(tl.detect_threshold, tl.detect_frames)
        la = config.look_around
        self.heading_hold = HeadingHold(math.radians(la.heading_tolerance_deg), la.heading_gain)
        self.look_arounds: deque[LookAroundResult] = deque(maxlen=100)
        self.outcome: str | None = None
        self.last_command = MotionCommand()
        self._machine = MissionMachine(self._callbacks(), listener)
        # mission bookkeeping
        self._started_at: float | None = None
        self._start_distance: float | None = None
        self._heading: float | None = None
        self._heading_stamp = 0.0
        self._distance: float | None = None
        self._halted_from: str | None = None
        self._operator_halt = False
        self._supervisor_halt = False
        self._halt_had_operator = False
        self._heading_goal: float | None = None
        self._navigate_since = 0.0
        self._trapped_at = 0.0
        self._trap_heading: float | None = None
        self._blocked: tuple[float, tuple[float, float]] | None = None  # (when, way out)
        self._backup_way: tuple[float, float] | None = None  # planned for this trap
        self._perception_at: float | None = None
        self._last_mix = MotionCommand()
        self._manual_command: MotionCommand | None = None
        self._manual_at = 0.0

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
        return self._halted_from

    @property
    def heading_goal(self) -> float | None:
        return self._heading_goal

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
        return self._machine.fire("halt", self._now(now), reason, source=OPERATOR)

    def resume(self, now: float | None = None) -> bool:
        """Clear the operator halt; refused while the supervisor still halts."""
        return self._machine.fire("resume", self._now(now), "resume requested", source=OPERATOR)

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
        self._manual_command = command
        self._manual_at = self._now(now)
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
    ) -> MotionCommand:
        """One control tick: update the inputs, run the current state, return its command.

        ``halted`` is the supervisor's halt flag (LiDAR kill-switch or any hold);
        ``forward_range`` the free distance ahead (m) for the target success rule.
        """
        t = self._now(now)
        self._supervisor_halt = bool(halted)
        self._observe(pose, attitude)
        p = self._accept(perception, t)
        command = self._behave(t, p, forward_range)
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
        return fix_familiarity(perception, self.config.ablation.familiarity_fixed)

    def _fresh(self, now: float) -> bool:
        limit = self.config.mixer.stale_perception_s
        return self._perception_at is not None and now - self._perception_at <= limit

    def _behave(
        self, now: float, p: Perception | None, forward_range: float | None
    ) -> MotionCommand:
        state = self.state
        if state in (IDLE, DONE, FAILED):
            return MotionCommand()
        if state == MANUAL:
            return self._manual_step(now)
        if self._over_limits(now):
            return MotionCommand()
        if state in MOVING and self._supervisor_halt:
            self._note_blocked(now, state)
            self._machine.fire("halt", now, "supervisor halt asserted", source=SUPERVISOR)
            return MotionCommand()
        if state == HALTED:
            return self._halted_step(now)
        if state == LOOK_AROUND:
            return self._look_around_step(now, p)
        if state == NAVIGATE:
            return self._navigate_step(now, p)
        if state == TARGET_LOCK:
            return self._target_lock_step(now, p, forward_range)
        return self._trapped_step(now)

    # ------------------------------------------------------------------ per state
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

    def _manual_step(self, now: float) -> MotionCommand:
        timeout = self.config.supervisor.command_timeout_s
        if self._manual_command is None or now - self._manual_at > timeout:
            return MotionCommand()
        return self._manual_command

    def _halted_step(self, now: float) -> MotionCommand:
        if not (self._operator_halt or self._supervisor_halt):
            self._machine.fire("resume", now, "halt cleared", source=SUPERVISOR)
        elif not self._operator_halt and self._halted_from in (NAVIGATE, TARGET_LOCK):
            verdict = self.trap.update(now, self._distance or 0.0, halted=True)
            if verdict is not None:
                self._machine.fire("trap", now, verdict.reason)
        return MotionCommand()

    def _publish(self, result: LookAroundResult) -> None:
        self.look_arounds.append(result)
        if self.on_look_around is not None:
            self.on_look_around(result)

    def _look_around_step(self, now: float, p: Perception | None) -> MotionCommand:
        if self._heading is not None:
            self.scan.observe_heading(self._heading_stamp, self._heading)
        if p is not None:
            self.scan.add_frame(p)
            if self.sighting.update(p):
                self._publish(self.scan.result(now))
                score = float(p.target.max())
                self._machine.fire("spot", now, f"target {score:.2f} seen during look-around")
                return MotionCommand()
        if self.scan.done(now):
            result = self.scan.result(now)
            self._publish(result)
            best = result.best
            if best is None:
                self._machine.fire("fail", now, "look-around saw no usable frame")
            else:
                reason = f"C0 heading {math.degrees(best.heading):.0f} deg, score {best.score:.2f}"
                if not result.complete:
                    reason += f" (timed out after {math.degrees(result.turned):.0f} deg)"
                self._machine.fire("scan_done", now, reason, heading=best.heading)
            return MotionCommand()
        return MotionCommand(yaw_rate=self.scan.yaw_rate())

    def _navigate_step(self, now: float, p: Perception | None) -> MotionCommand:
        if p is not None and self.sighting.update(p):
            score = float(p.target.max())
            self._machine.fire("spot", now, f"target {score:.2f} seen while navigating")
            return MotionCommand()
        goal, heading = self._heading_goal, self._heading
        if goal is not None and heading is not None:
            timeout = now - self._navigate_since > self.config.look_around.timeout_s
            if not (self.heading_hold.aligned(goal, heading) or timeout):
                return MotionCommand(yaw_rate=self.heading_hold.yaw_rate(goal, heading))
            self._heading_goal = None
            self.trap.reset(now, self._distance or 0.0)
        verdict = self.trap.update(now, self._distance or 0.0, halted=False)
        if verdict is not None:
            self._machine.fire("trap", now, verdict.reason)
            return MotionCommand()
        if not self._fresh(now):
            return MotionCommand()
        if p is not None:
            self._last_mix = self.mixer.mix(p, now)
        return self._last_mix

    def _target_lock_step(
        self, now: float, p: Perception | None, forward_range: float | None
    ) -> MotionCommand:
        step = self.lock.update(now, p, forward_range)
        if step.success:
            self._machine.fire("succeed", now, step.reason)
            return MotionCommand()
        if step.lost:
            self._machine.fire("lose", now, step.reason)
            return MotionCommand()
        verdict = self.trap.update(now, self._distance or 0.0, halted=False)
        if verdict is not None:
            self._machine.fire("trap", now, verdict.reason)
            return MotionCommand()
        return step.command if self._fresh(now) else MotionCommand()

    def _note_blocked(self, now: float, state: str) -> None:
        """Remember which way leads back out when the supervisor halts a drive."""
        if state not in (NAVIGATE, TARGET_LOCK):
            return
        way = away_from(self.last_command.vx, self.last_command.vy, self._omni)
        if way is not None:
            self._blocked = (now, way)

    def _trapped_step(self, now: float) -> MotionCommand:
        if now - self._trapped_at < self.config.trap.settle_s:
            return MotionCommand()
        if self._backup_way is not None:  # settled: start the planned back-up
            self.backup.begin(now, self._distance or 0.0, self._backup_way)
            self._backup_way = None
        note = ""
        if self.backup.active:
            step = self.backup.update(now, self._distance or 0.0)
            if not step.done:
                return step.command
            note = f"; {step.reason}"
        heading = self._trap_heading
        where = "unknown" if heading is None else f"{math.degrees(heading):.0f} deg"
        self._machine.fire("recover", now, f"recovering from trap at {where}{note}", trap=heading)
        return MotionCommand()

    # ------------------------------------------------------------------ guards and callbacks
    def _callbacks(self) -> dict[str, Callable[[EventData], object]]:
        return {
            "look_around_enabled": lambda _ev: self.config.ablation.look_around,
            "halted_while_driving": lambda _ev: (
                self._halted_from in (NAVIGATE, TARGET_LOCK) and not self._operator_halt
            ),
            "returns_here": lambda ev: ev.transition.dest == self._halted_from,
            "halt_clear": lambda _ev: not (self._operator_halt or self._supervisor_halt),
            "release_halt": self._release_halt,
            "remember_halt": self._remember_halt,
            "end_halt": self._end_halt,
            "begin_mission": self._begin_mission,
            "begin_look_around": self._begin_look_around,
            "begin_navigate": self._begin_navigate,
            "begin_target_lock": self._begin_target_lock,
            "begin_trapped": self._begin_trapped,
            "finish_mission": self._finish_mission,
            "begin_manual": self._begin_manual,
            "end_manual": self._end_manual,
        }

    @staticmethod
    def _at(ev: EventData) -> float:
        return float(ev.kwargs["now"])

    def _begin_mission(self, ev: EventData) -> None:
        self._started_at = self._at(ev)
        self._start_distance = self._distance
        self.outcome = None
        self.look_arounds.clear()
        self._operator_halt = self._halt_had_operator = False
        self._halted_from = self._trap_heading = None
        self._blocked = self._backup_way = None
        self.backup.cancel()

    def _begin_look_around(self, ev: EventData) -> None:
        self.scan.begin(self._at(ev), self._heading, ev.kwargs.get("trap"))
        self.sighting.reset()

    def _begin_navigate(self, ev: EventData) -> None:
        now = self._at(ev)
        self._heading_goal = ev.kwargs.get("heading")
        self._navigate_since = now
        self._last_mix = MotionCommand()
        self.trap.reset(now, self._distance or 0.0)
        self.sighting.reset()

    def _begin_target_lock(self, ev: EventData) -> None:
        now = self._at(ev)
        self.lock.begin(now)
        self.trap.reset(now, self._distance or 0.0)

    def _begin_trapped(self, ev: EventData) -> None:
        now = self._at(ev)
        self._trapped_at = now
        self._trap_heading = self._heading
        self._halted_from = None
        self.backup.cancel()
        blocked, self._blocked = self._blocked, None
        recent = blocked is not None and now - blocked[0] <= self.config.trap.window_s
        self._backup_way = blocked[1] if recent and self.backup.enabled else None  # type: ignore[index]

    def _finish_mission(self, ev: EventData) -> None:
        self.outcome = f"{ev.transition.dest}: {ev.kwargs.get('reason', '')}"

    def _remember_halt(self, ev: EventData) -> None:
        if ev.kwargs.get("source") == OPERATOR:
            self._operator_halt = self._halt_had_operator = True
        if ev.transition.source != HALTED:
            self._halted_from = ev.transition.source

    def _release_halt(self, ev: EventData) -> None:
        if ev.kwargs.get("source") == OPERATOR:
            self._operator_halt = False

    def _end_halt(self, ev: EventData) -> None:
        if self._halt_had_operator:  # a deliberate stop is not a lack of progress
            self.trap.reset(self._at(ev), self._distance or 0.0)
        self._halted_from = None
        self._halt_had_operator = False

    def _begin_manual(self, _ev: EventData) -> None:
        self._manual_command = None
        self._operator_halt = self._halt_had_operator = False
        self._halted_from = None

    def _end_manual(self, _ev: EventData) -> None:
        self._manual_command = None
