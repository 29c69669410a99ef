"""Each mode (statemachine/modes/) on its own, through the Mode interface: enter, step, exit.

No machine and no Mission: a recorder stands in for the trigger, ticks carry explicit times.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from hal.perception import Perception
from hal.settings import Geometry
from hal.types import MotionCommand
from statemachine.backup import BackUp
from statemachine.heading import HeadingHold
from statemachine.look_around import LookAroundResult, LookAroundScan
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
from statemachine.settings import LookAround, Mixer, TargetLock, Trap
from statemachine.settings import Trail as TrailSettings
from statemachine.table import (
    DONE,
    FAILED,
    HALTED,
    IDLE,
    LOOK_AROUND,
    MANUAL,
    NAVIGATE,
    TARGET_LOCK,
    TRAPPED,
)
from statemachine.target_lock import TargetLockBehaviour, TargetSighting
from statemachine.trail import Trail
from statemachine.trap import TrapDetector

HFOV = math.radians(90.0)
SPEED = 1.0  # cruise and approach speed of the modes under test, m/s


class Fired:
    """Stands in for the machine's fire: records every trigger and takes it."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, float, str, dict[str, Any]]] = []

    def __call__(self, trigger: str, now: float, reason: str = "", **kwargs: Any) -> bool:
        self.calls.append((trigger, now, reason, kwargs))
        return True

    @property
    def triggers(self) -> list[str]:
        return [c[0] for c in self.calls]


def frame(
    stamp: float, nav: float = 0.6, target: np.ndarray | float = -0.5, rows: int = 2
) -> Perception:
    return Perception(
        navigability=np.full((rows, 3), nav),
        target=np.broadcast_to(np.asarray(target, dtype=float), (rows, 3)).copy(),
        familiarity=np.zeros((rows, 3)),
        std=np.full((rows, 3), 50.0),
        stamp=stamp,
    )


def sighting() -> TargetSighting:
    s = TargetLock()
    return TargetSighting(s.detect_threshold, s.detect_frames)


def look_around_mode(fire: Fired, published: list[LookAroundResult]) -> LookAroundMode:
    scan = LookAroundScan(LookAround(), HFOV, Mixer().row_decay, TargetLock().detect_threshold)
    return LookAroundMode(scan, sighting(), published.append, fire)


def navigate_mode(fire: Fired, trail: Trail | None = None) -> NavigateMode:
    la = LookAround()
    return NavigateMode(
        MotionMixer(Mixer(), Geometry(), SPEED),
        HeadingHold(math.radians(la.heading_tolerance_deg), la.heading_gain),
        turn_timeout_s=la.timeout_s,
        sighting=sighting(),
        trap=TrapDetector(Trap()),
        trail=trail or Trail(TrailSettings()),
        fire=fire,
    )


def target_lock_mode(fire: Fired) -> TargetLockMode:
    return TargetLockMode(
        TargetLockBehaviour(TargetLock(), HFOV, SPEED),
        TrapDetector(Trap()),
        Trail(TrailSettings()),
        fire,
    )


def trapped_mode(fire: Fired, settings: Trap | None = None) -> TrappedMode:
    s = settings or Trap()
    return TrappedMode(s, BackUp(s), omni=True, fire=fire)


MODES: dict[str, Callable[[Fired], Mode]] = {
    "stopped": lambda fire: StoppedMode(),
    "manual": lambda fire: ManualMode(0.5),
    "halted": lambda fire: HaltedMode(TrapDetector(Trap()), fire),
    "look_around": lambda fire: look_around_mode(fire, []),
    "navigate": navigate_mode,
    "target_lock": target_lock_mode,
    "trapped": trapped_mode,
}


# ---------------------------------------------------------------- the interface
@pytest.mark.parametrize("name", sorted(MODES))
def test_every_mode_implements_enter_step_exit(name: str) -> None:
    mode = MODES[name](Fired())
    assert isinstance(mode, Mode)
    mode.enter(Tick(now=1.0, heading=0.0), Change("start", IDLE, LOOK_AROUND))
    assert isinstance(mode.step(Tick(now=1.1, heading=0.0, perception=frame(1.1))), MotionCommand)
    mode.exit(Tick(now=1.2), Change("manual", LOOK_AROUND, MANUAL))


@pytest.mark.parametrize(
    "entry",
    [("reset", DONE, IDLE), ("succeed", TARGET_LOCK, DONE), ("fail", NAVIGATE, FAILED)],
)
def test_idle_done_and_failed_command_zero_whatever_they_see(entry: tuple[str, str, str]) -> None:
    mode = StoppedMode()
    mode.enter(Tick(now=3.0), Change(*entry))
    tick = Tick(now=3.1, perception=frame(3.1, nav=1.0), heading=0.5, fresh=True)
    assert mode.step(tick).is_zero()


# ---------------------------------------------------------------- manual
def test_manual_drives_the_newest_command_until_it_is_older_than_the_timeout() -> None:
    mode = ManualMode(timeout_s=0.5)
    mode.enter(Tick(now=0.0), Change("manual", IDLE, MANUAL))
    assert mode.step(Tick(now=0.1)).is_zero()  # nothing received yet
    mode.command(MotionCommand(vx=0.2), now=0.5)
    mode.command(MotionCommand(vx=0.4, yaw_rate=0.1), now=1.0)
    assert mode.step(Tick(now=1.25)) == MotionCommand(vx=0.4, yaw_rate=0.1)
    assert mode.step(Tick(now=1.5)).vx == 0.4  # exactly the timeout old: still valid
    assert mode.step(Tick(now=1.5001)).is_zero()


def test_manual_forgets_the_command_on_exit_and_on_a_new_entry() -> None:
    mode = ManualMode(timeout_s=0.5)
    mode.command(MotionCommand(vx=0.4), now=1.0)
    mode.exit(Tick(now=1.1), Change("release_manual", MANUAL, IDLE))
    assert mode.step(Tick(now=1.1)).is_zero()
    mode.command(MotionCommand(vx=0.4), now=2.0)
    mode.enter(Tick(now=2.1), Change("manual", IDLE, MANUAL))
    assert mode.step(Tick(now=2.1)).is_zero()


# ---------------------------------------------------------------- halted
def test_halted_commands_zero_and_resumes_once_the_supervisor_clears() -> None:
    fire = Fired()
    mode = HaltedMode(TrapDetector(Trap()), fire)
    mode.enter(Tick(now=1.0), Change("halt", LOOK_AROUND, HALTED, by=SUPERVISOR))
    assert mode.interrupted == LOOK_AROUND
    assert mode.step(Tick(now=1.1, halted=True)).is_zero() and fire.calls == []
    assert mode.step(Tick(now=1.2, halted=False)).is_zero()
    assert fire.calls == [("resume", 1.2, "halt cleared", {"by": SUPERVISOR})]
    mode.exit(Tick(now=1.2), Change("resume", HALTED, LOOK_AROUND, by=SUPERVISOR))
    assert mode.interrupted is None


def test_an_operator_halt_latches_until_the_operator_releases_it() -> None:
    fire = Fired()
    mode = HaltedMode(TrapDetector(Trap()), fire)
    mode.enter(Tick(now=1.0), Change("halt", NAVIGATE, HALTED, by=OPERATOR))
    for i in range(50):  # a deliberate stop is never a trap, however long
        assert mode.step(Tick(now=1.1 + 0.1 * i, halted=i < 40)).is_zero()
    assert fire.calls == [] and not mode.clear(supervisor_halt=False)
    mode.release(OPERATOR)
    assert mode.clear(supervisor_halt=False) and not mode.clear(supervisor_halt=True)
    mode.step(Tick(now=7.0))
    assert fire.triggers == ["resume"]


def test_a_second_halt_while_halted_latches_the_operator_halt() -> None:
    mode = HaltedMode(TrapDetector(Trap()), Fired())
    mode.enter(Tick(now=1.0), Change("halt", NAVIGATE, HALTED, by=SUPERVISOR))
    assert mode.holds_drive
    mode.latch(OPERATOR)
    assert mode.operator and not mode.holds_drive and mode.interrupted == NAVIGATE


@pytest.mark.parametrize(("interrupted", "trapped"), [(NAVIGATE, True), (LOOK_AROUND, False)])
def test_a_supervisor_halt_held_on_a_drive_is_a_trap(interrupted: str, trapped: bool) -> None:
    fire = Fired()
    trap = Trap()
    mode = HaltedMode(TrapDetector(trap), fire)
    mode.enter(Tick(now=0.0), Change("halt", interrupted, HALTED, by=SUPERVISOR))
    for i in range(round(trap.halt_timeout_s / 0.1) + 1):
        mode.step(Tick(now=0.1 * i, halted=True, distance=1.0))
    assert fire.triggers == (["trap"] if trapped else [])
    if trapped:
        assert "proximity halt" in fire.calls[0][2]
        mode.exit(Tick(now=2.0), Change("trap", HALTED, TRAPPED))
        assert mode.interrupted is None


def test_forget_drops_the_halt_record() -> None:
    mode = HaltedMode(TrapDetector(Trap()), Fired())
    mode.enter(Tick(now=1.0), Change("halt", TARGET_LOCK, HALTED, by=OPERATOR))
    mode.forget()
    assert mode.interrupted is None and not mode.operator


# ---------------------------------------------------------------- look-around
def turn(mode: LookAroundMode, fire: Fired, frames: bool) -> float:
    """Step the mode at 10 Hz, the FC heading following its command, until it fires."""
    heading, t, rate = 0.0, 0.0, 0.0
    while not fire.calls and t < LookAround().timeout_s + 1.0:
        t = round(t + 0.1, 9)
        heading += rate * 0.1
        p = frame(t) if frames else None
        cmd = mode.step(Tick(now=t, perception=p, heading=heading, heading_stamp=t))
        rate = cmd.yaw_rate
    return t


def test_look_around_turns_in_place_at_the_configured_rate() -> None:
    mode = look_around_mode(Fired(), [])
    mode.enter(Tick(now=0.0, heading=0.0), Change("start", IDLE, LOOK_AROUND))
    cmd = mode.step(Tick(now=0.1, perception=frame(0.1), heading=0.0, heading_stamp=0.1))
    assert cmd.yaw_rate == pytest.approx(LookAround().yaw_rate_rad_s)
    assert cmd.vx == cmd.vy == 0.0


def test_a_full_turn_hands_navigate_the_best_heading() -> None:
    fire, published = Fired(), []
    mode = look_around_mode(fire, published)
    mode.enter(Tick(now=0.0, heading=0.0), Change("start", IDLE, LOOK_AROUND))
    t = turn(mode, fire, frames=True)
    assert fire.triggers == ["scan_done"]
    assert t == pytest.approx(2 * math.pi / LookAround().yaw_rate_rad_s, abs=0.2)
    (result,) = published
    assert result.complete and result.best is not None
    assert fire.calls[0][3] == {"goal": result.best.heading}


def test_a_turn_without_frames_fails() -> None:
    fire, published = Fired(), []
    mode = look_around_mode(fire, published)
    mode.enter(Tick(now=0.0, heading=0.0), Change("start", IDLE, LOOK_AROUND))
    turn(mode, fire, frames=False)
    assert fire.triggers == ["fail"] and published[0].best is None


def test_a_confirmed_sighting_ends_the_turn_in_target_lock() -> None:
    fire, published = Fired(), []
    mode = look_around_mode(fire, published)
    trap_heading = 1.0
    mode.enter(
        Tick(now=0.0, heading=0.0),
        Change("recover", TRAPPED, LOOK_AROUND, trap_heading=trap_heading),
    )
    for i in range(1, TargetLock().detect_frames + 1):
        cmd = mode.step(Tick(now=0.1 * i, perception=frame(0.1 * i, target=0.6), heading=0.0))
    assert fire.triggers == ["spot"] and cmd.is_zero()
    assert published[0].trap_heading == trap_heading


# ---------------------------------------------------------------- navigate
def test_navigate_turns_to_the_goal_then_mixes() -> None:
    fire = Fired()
    mode = navigate_mode(fire)
    mode.enter(Tick(now=0.0), Change("scan_done", LOOK_AROUND, NAVIGATE, goal=1.0))
    cmd = mode.step(Tick(now=0.1, perception=frame(0.1), heading=0.0, fresh=True))
    assert cmd.yaw_rate > 0 and cmd.vx == 0.0 and mode.heading_goal == 1.0
    cmd = mode.step(Tick(now=0.2, perception=frame(0.2), heading=1.0, fresh=True))
    assert mode.heading_goal is None and cmd.vx > 0 and fire.calls == []


def test_navigate_holds_the_last_mix_between_frames_and_stops_when_stale() -> None:
    mode = navigate_mode(Fired())
    mode.enter(Tick(now=0.0), Change("lose", TARGET_LOCK, NAVIGATE))
    mixed = mode.step(Tick(now=0.1, perception=frame(0.1), heading=0.0, fresh=True))
    assert mixed.vx > 0
    assert mode.step(Tick(now=0.2, heading=0.0, fresh=True)) == mixed
    assert mode.step(Tick(now=2.0, heading=0.0, fresh=False)).is_zero()


def test_navigate_spots_the_target() -> None:
    fire = Fired()
    mode = navigate_mode(fire)
    mode.enter(Tick(now=0.0), Change("start", IDLE, NAVIGATE))
    for i in range(1, TargetLock().detect_frames + 1):
        mode.step(Tick(now=0.1 * i, perception=frame(0.1 * i, target=0.6), fresh=True))
    assert fire.triggers == ["spot"]


def test_navigate_without_progress_is_a_trap() -> None:
    fire = Fired()
    mode = navigate_mode(fire)
    mode.enter(Tick(now=0.0, distance=3.0), Change("start", IDLE, NAVIGATE))
    t = 0.0
    while not fire.calls and t < 10.0:
        t = round(t + 0.1, 9)
        mode.step(Tick(now=t, perception=frame(t), distance=3.0, fresh=True))
    assert fire.triggers == ["trap"] and t == pytest.approx(Trap().window_s)


@pytest.mark.parametrize("stall_marks", [True, False])
def test_a_stall_marks_the_way_ahead_so_the_next_look_around_avoids_it(stall_marks: bool) -> None:
    """Stalled facing north: north is blocked on the trail afterwards, east is not."""
    fire = Fired()
    trail = Trail(TrailSettings(stall_marks=stall_marks))
    trail.add(0.0, 0.0)
    mode = navigate_mode(fire, trail)
    north = math.pi / 2
    mode.enter(Tick(now=0.0, distance=3.0, heading=north), Change("start", IDLE, NAVIGATE))
    t = 0.0
    while not fire.calls and t < 10.0:
        t = round(t + 0.1, 9)
        mode.step(Tick(now=t, perception=frame(t), heading=north, distance=3.0, fresh=True))
    assert fire.triggers == ["trap"]
    assert trail.blocked(np.array([north, 0.0])).tolist() == (
        [1.0, 0.0] if stall_marks else [0.0, 0.0]
    )


# ---------------------------------------------------------------- target lock
def left_target(stamp: float, near: float = -0.5) -> Perception:
    target = np.array([[near, -0.5, -0.5], [0.6, -0.5, -0.5]])
    return frame(stamp, target=target)


def test_target_lock_steers_toward_the_target_and_approaches() -> None:
    mode = target_lock_mode(Fired())
    mode.enter(Tick(now=0.0), Change("spot", NAVIGATE, TARGET_LOCK))
    cmd = mode.step(Tick(now=0.1, perception=left_target(0.1), fresh=True))
    assert cmd.yaw_rate > 0 and 0 < cmd.vx < SPEED
    assert mode.step(Tick(now=2.0, fresh=False)).is_zero()  # stale: stop


def test_target_lock_succeeds_on_the_near_row_ahead() -> None:
    fire = Fired()
    mode = target_lock_mode(fire)
    mode.enter(Tick(now=0.0), Change("spot", NAVIGATE, TARGET_LOCK))
    frames = TargetLock().success_frames
    for i in range(1, frames + 1):  # off to the left, with a wall 0.5 m ahead: not yet
        p = left_target(0.1 * i, near=0.6)
        mode.step(Tick(now=0.1 * i, perception=p, forward_range=0.5, fresh=True))
    assert fire.triggers == []
    for i in range(frames + 1, 2 * frames + 1):
        p = frame(0.1 * i, target=np.array([[-0.5, 0.6, -0.5], [-0.5, 0.6, -0.5]]))
        cmd = mode.step(Tick(now=0.1 * i, perception=p, forward_range=0.5, fresh=True))
    assert fire.triggers == ["succeed"] and cmd.is_zero()


def test_target_lock_loses_an_unseen_target() -> None:
    fire = Fired()
    mode = target_lock_mode(fire)
    mode.enter(Tick(now=0.0, distance=0.0), Change("spot", NAVIGATE, TARGET_LOCK))
    timeout = TargetLock().lost_timeout_s
    t = 0.0
    while not fire.calls and t < 10.0:
        t = round(t + 0.1, 9)
        mode.step(Tick(now=t, perception=frame(t), distance=t, fresh=True))
    assert fire.triggers == ["lose"] and t == pytest.approx(timeout)


# ---------------------------------------------------------------- trapped
def test_trapped_settles_then_recovers_with_the_trap_heading() -> None:
    fire = Fired()
    mode = trapped_mode(fire)
    mode.enter(Tick(now=10.0, heading=0.7), Change("trap", NAVIGATE, TRAPPED))
    assert mode.step(Tick(now=10.1, heading=0.0)).is_zero() and fire.calls == []
    assert mode.step(Tick(now=10.0 + Trap().settle_s, heading=0.0)).is_zero()
    assert fire.triggers == ["recover"] and fire.calls[0][3] == {"trap_heading": 0.7}


def test_trapped_backs_away_from_a_recent_supervisor_halt() -> None:
    fire = Fired()
    s = Trap()
    mode = trapped_mode(fire, s)
    mode.note_blocked(9.0, MotionCommand(vx=0.5))
    mode.enter(Tick(now=10.0, heading=0.0), Change("trap", HALTED, TRAPPED))
    t = 10.0 + s.settle_s
    cmd = mode.step(Tick(now=t, distance=1.0))
    assert cmd.vx == pytest.approx(-s.backup_speed_m_s) and cmd.vy == 0.0
    cmd = mode.step(Tick(now=t + 1.0, distance=1.0 + s.backup_distance_m))
    assert cmd.is_zero() and fire.triggers == ["recover"] and "backed up" in fire.calls[0][2]


@pytest.mark.parametrize("blocked_at", [4.0, None])
def test_trapped_does_not_back_up_without_a_recent_halt(blocked_at: float | None) -> None:
    fire = Fired()
    s = Trap()
    mode = trapped_mode(fire, s)
    if blocked_at is not None:  # longer ago than trap.window_s
        mode.note_blocked(blocked_at, MotionCommand(vx=0.5))
    mode.enter(Tick(now=10.0), Change("trap", NAVIGATE, TRAPPED))
    assert mode.step(Tick(now=10.0 + s.settle_s)).is_zero()
    assert fire.triggers == ["recover"] and "backed" not in fire.calls[0][2]


def test_a_new_mission_forgets_what_the_last_one_ran_into() -> None:
    fire = Fired()
    mode = trapped_mode(fire)
    mode.note_blocked(9.0, MotionCommand(vx=0.5))
    mode.forget()
    mode.enter(Tick(now=10.0), Change("trap", NAVIGATE, TRAPPED))
    assert mode.step(Tick(now=11.0)).is_zero() and fire.triggers == ["recover"]
    assert not mode.backup.active
