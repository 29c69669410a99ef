"""Mission state machine: every transition of the table, refusals, records, inputs, the cap."""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from support.clock import ManualClock
from support.grids import perception
from support.mission import FrameSource, MissionRig

from hal.perception import Perception
from hal.settings import Geometry
from hal.types import Attitude, MotionCommand, Pose, wrap_angle
from rover_fw.config.schema import RoverConfig
from statemachine.angles import column_bearings, difference
from statemachine.machine import MissionMachine
from statemachine.mission import Mission
from statemachine.settings import Ablation, Limits, Mixer
from statemachine.table import (
    COMMANDS,
    DONE,
    FAILED,
    HALTED,
    IDLE,
    LOOK_AROUND,
    MANUAL,
    MOVING,
    NAVIGATE,
    STATES,
    TARGET_LOCK,
    TRANSITIONS,
    TRAPPED,
)

HFOV = math.radians(90.0)


def frame(
    stamp: float,
    nav: float = 0.6,
    near_target: float = -0.5,
    far_target: float = -0.5,
    fam: np.ndarray | None = None,
) -> Perception:
    """Free floor with the target scores of the centre column given."""
    target = [[-0.5, near_target, -0.5], [-0.5, far_target, -0.5]]
    return perception(stamp, nav=nav, target=target, fam=0.0 if fam is None else fam)


def target_near(rig: MissionRig) -> Perception:
    return frame(rig.t, near_target=0.6, far_target=0.6)


def target_far(rig: MissionRig) -> Perception:
    return frame(rig.t, far_target=0.4)


def open_towards(deg: float) -> FrameSource:
    """World where only headings within 30 deg of ``deg`` are navigable."""

    def source(rig: MissionRig) -> Perception:
        looks = [wrap_angle(rig.yaw + b) for b in column_bearings(3, HFOV)]
        nav = [
            0.8 if abs(difference(h, math.radians(deg))) < math.radians(30) else -0.6 for h in looks
        ]
        return perception(rig.t, nav=nav)

    return source


# ---------------------------------------------------------------- getting into each state
def to_look_around(rig: MissionRig) -> None:
    assert rig.mission.start(now=rig.t)


def to_navigate(rig: MissionRig) -> None:
    to_look_around(rig)
    rig.until(NAVIGATE)


def to_target_lock(rig: MissionRig) -> None:
    to_navigate(rig)
    rig.until(TARGET_LOCK, target_far)


def to_trapped(rig: MissionRig) -> None:
    to_navigate(rig)
    rig.until(TRAPPED, move=False)


def to_halted(rig: MissionRig) -> None:
    to_navigate(rig)
    rig.tick(halted=True)


def to_manual(rig: MissionRig) -> None:
    assert rig.mission.manual(now=rig.t)


def to_done(rig: MissionRig) -> None:
    to_target_lock(rig)
    rig.until(DONE, target_near)


def to_failed(rig: MissionRig) -> None:
    to_navigate(rig)
    rig.t += RoverConfig().limits.time_limit_s
    rig.tick()


REACH: dict[str, Callable[[MissionRig], None]] = {
    IDLE: lambda rig: None,
    LOOK_AROUND: to_look_around,
    NAVIGATE: to_navigate,
    TARGET_LOCK: to_target_lock,
    TRAPPED: to_trapped,
    HALTED: to_halted,
    MANUAL: to_manual,
    DONE: to_done,
    FAILED: to_failed,
}


def test_spec_is_consistent() -> None:
    assert set(COMMANDS) == set(STATES) == set(REACH)
    for t in TRANSITIONS:
        sources = [t["source"]] if isinstance(t["source"], str) else t["source"]
        assert set(sources) <= set(STATES) and t["dest"] in (*STATES, None)


@pytest.mark.parametrize("state", STATES)
def test_every_state_is_reachable(state: str) -> None:
    rig = MissionRig()
    REACH[state](rig)
    assert rig.state == state


# ---------------------------------------------------------------- start
def test_start_begins_with_the_initial_look_around() -> None:
    rig = MissionRig()
    to_look_around(rig)
    record = rig.last()
    assert (record.source, record.dest, record.trigger) == (IDLE, LOOK_AROUND, "start")
    assert record.time == rig.t and record.reason
    cmd = rig.tick()
    assert cmd.yaw_rate == pytest.approx(RoverConfig().look_around.yaw_rate_rad_s)
    assert cmd.vx == cmd.vy == 0.0


def test_start_without_look_around_drives_at_once() -> None:
    rig = MissionRig(RoverConfig(ablation=Ablation(look_around=False)))
    assert rig.mission.start(now=rig.t)
    assert rig.state == NAVIGATE and rig.mission.heading_goal is None
    assert rig.tick().vx > 0


# ---------------------------------------------------------------- look-around
def test_look_around_ends_in_navigate_toward_c0() -> None:
    seen: list[Any] = []
    rig = MissionRig(on_look_around=seen.append)
    rig.yaw = 0.3
    to_look_around(rig)
    rig.until(NAVIGATE, open_towards(100))
    record = rig.last()
    assert record.trigger == "scan_done" and "C0 heading" in record.reason
    result = rig.mission.last_look_around
    assert result is not None and seen == [result] and result.complete
    goal = rig.mission.heading_goal
    assert goal is not None and abs(math.degrees(difference(goal, math.radians(100)))) < 12
    # navigate first turns to the chosen heading, then the mixer drives
    first = rig.tick(open_towards(100))
    assert first.vx == 0.0 and first.yaw_rate != 0.0
    for _ in range(60):
        rig.tick(open_towards(100))
    assert rig.mission.heading_goal is None and rig.mission.last_command.vx > 0
    assert abs(math.degrees(difference(rig.yaw, math.radians(100)))) < 20


def test_target_seen_during_look_around_locks_on() -> None:
    rig = MissionRig()
    to_look_around(rig)
    for _ in range(10):
        rig.tick()
    rig.tick(target_far)
    assert rig.state == LOOK_AROUND  # one frame is not yet a sighting (detect_frames=2)
    rig.tick(target_far)
    assert rig.state == TARGET_LOCK and rig.last().trigger == "spot"
    result = rig.mission.last_look_around
    assert result is not None and not result.complete
    assert result.candidates[0].target


def test_look_around_without_any_frame_fails() -> None:
    rig = MissionRig()
    to_look_around(rig)
    rig.until(FAILED, None)
    assert "no usable frame" in rig.last().reason


# ---------------------------------------------------------------- navigate
def test_sighting_while_navigating_locks_on() -> None:
    rig = MissionRig()
    to_navigate(rig)
    rig.tick(target_far)
    rig.tick(target_far)
    assert rig.state == TARGET_LOCK
    assert (rig.last().source, rig.last().trigger) == (NAVIGATE, "spot")


def test_no_progress_while_navigating_is_a_trap() -> None:
    rig = MissionRig()
    to_navigate(rig)
    entered = rig.t
    rig.until(TRAPPED, move=False)
    record = rig.last()
    assert (record.source, record.trigger) == (NAVIGATE, "trap")
    assert "travelled 0.000 m" in record.reason
    assert record.time - entered == pytest.approx(5.0, abs=0.15)
    assert rig.tick().is_zero()


def test_progress_is_not_a_trap() -> None:
    rig = MissionRig()
    to_navigate(rig)
    for _ in range(150):
        rig.tick()
    assert rig.state == NAVIGATE and rig.mission.mission_distance() > 3.0


def test_no_progress_in_target_lock_is_a_trap() -> None:
    rig = MissionRig()
    to_target_lock(rig)
    rig.until(TRAPPED, target_far, move=False)
    assert rig.last().source == TARGET_LOCK


def test_a_trap_while_approaching_holds_off_the_next_lock() -> None:
    """The recovery look-around turns its full circle instead of locking on at once."""
    rig = MissionRig()
    to_target_lock(rig)
    rig.until(TRAPPED, target_far, move=False)
    trapped_at = rig.t
    rig.until(LOOK_AROUND, target_far)
    rig.until(NAVIGATE, target_far)  # the target in view all along: no spot during the turn
    assert rig.last().trigger == "scan_done"
    rig.until(TARGET_LOCK, target_far)
    retry = RoverConfig().target_lock.retry_after_trap_s
    assert rig.t >= trapped_at + retry
    fresh = MissionRig()  # a trap from navigate holds nothing off
    to_trapped(fresh)
    fresh.until(LOOK_AROUND)
    fresh.until(TARGET_LOCK, target_far)
    assert fresh.last().source == LOOK_AROUND


def test_held_proximity_halt_is_a_trap() -> None:
    rig = MissionRig()
    to_navigate(rig)
    rig.tick(halted=True)
    assert rig.state == HALTED and rig.mission.halted_from == NAVIGATE
    rig.until(TRAPPED, halted=True)
    record = rig.last()
    assert (record.source, record.trigger) == (HALTED, "trap") and "proximity halt" in record.reason


# ---------------------------------------------------------------- trapped
def test_trapped_recovers_with_a_rewarded_look_around() -> None:
    rig = MissionRig()
    to_trapped(rig)
    trap_heading = rig.yaw
    rig.tick()
    assert rig.state == TRAPPED  # settles first
    rig.until(LOOK_AROUND)
    assert rig.last().trigger == "recover"
    assert rig.mission.scan.trap_heading == pytest.approx(wrap_angle(trap_heading))
    rig.until(NAVIGATE)
    result = rig.mission.last_look_around
    assert result is not None and result.trap_heading is not None


def test_trapped_without_look_around_fails() -> None:
    rig = MissionRig(RoverConfig(ablation=Ablation(look_around=False)))
    rig.mission.start(now=rig.t)
    rig.until(TRAPPED, move=False)
    rig.until(FAILED)
    assert rig.last().trigger == "recover"
    assert rig.mission.outcome is not None and rig.mission.outcome.startswith("failed")


# ---------------------------------------------------------------- target lock
def test_target_lost_for_t_returns_to_navigate() -> None:
    rig = MissionRig()
    to_target_lock(rig)
    locked = rig.t
    rig.until(NAVIGATE)
    record = rig.last()
    assert record.trigger == "lose" and "not seen" in record.reason
    assert record.time - locked == pytest.approx(RoverConfig().target_lock.lost_timeout_s, abs=0.15)


def test_success_rule_ends_the_mission_done() -> None:
    rig = MissionRig()
    to_target_lock(rig)
    for _ in range(RoverConfig().target_lock.success_frames - 1):
        rig.tick(target_near)
        assert rig.state == TARGET_LOCK
    rig.tick(target_near)
    assert rig.state == DONE and rig.last().trigger == "succeed"
    assert rig.mission.outcome is not None and rig.mission.outcome.startswith("done: near-row")
    assert rig.tick(target_near).is_zero()


# ---------------------------------------------------------------- limits
@pytest.mark.parametrize("state", [*MOVING, HALTED])
@pytest.mark.parametrize("limit", ["distance", "time"])
def test_limits_fail_the_mission(state: str, limit: str) -> None:
    rig = MissionRig()
    REACH[state](rig)
    limits = RoverConfig().limits
    if limit == "distance":
        rig.distance += limits.distance_limit_m + 1.0
    else:
        rig.t += limits.time_limit_s
    rig.tick(halted=state == HALTED, move=False)
    assert rig.state == FAILED
    record = rig.last()
    assert (record.source, record.trigger) == (state, "fail")
    bound = limits.distance_limit_m if limit == "distance" else limits.time_limit_s
    assert f"over the limit {bound}" in record.reason


def test_distance_is_counted_from_the_start() -> None:
    rig = MissionRig(RoverConfig(limits=Limits(distance_limit_m=5.0)))
    rig.distance = 50.0  # odometry from before the mission
    rig.tick()
    to_navigate(rig)
    assert rig.state == NAVIGATE and rig.mission.mission_distance() < 1.0


# ---------------------------------------------------------------- halts
@pytest.mark.parametrize("state", MOVING)
def test_supervisor_halt_and_resume_return_to_the_interrupted_state(state: str) -> None:
    rig = MissionRig()
    REACH[state](rig)
    assert rig.tick(halted=True).is_zero()
    assert rig.state == HALTED and rig.mission.halted_from == state
    assert (rig.last().source, rig.last().trigger) == (state, "halt")
    rig.tick(halted=False)
    assert rig.state == state
    assert (rig.last().source, rig.last().dest, rig.last().trigger) == (HALTED, state, "resume")


@pytest.mark.parametrize("state", MOVING)
def test_operator_halt_latches_until_resume(state: str) -> None:
    rig = MissionRig()
    REACH[state](rig)
    assert rig.mission.halt("GCS pause", now=rig.t)
    assert rig.last().reason == "GCS pause"
    for _ in range(80):  # 8 s: longer than the trap window, but a deliberate stop is no trap
        assert rig.tick().is_zero()
    assert rig.state == HALTED
    assert rig.mission.resume(now=rig.t)
    assert rig.state == state


def test_operator_resume_is_refused_while_the_supervisor_halts() -> None:
    rig = MissionRig()
    to_navigate(rig)
    rig.mission.halt("GCS pause", now=rig.t)
    rig.tick(halted=True)
    assert not rig.mission.resume(now=rig.t)
    assert rig.mission.refusals[-1].why == "guard not met"
    rig.tick(halted=True)
    assert rig.state == HALTED
    rig.tick(halted=False)  # the supervisor clears: the operator already resumed
    assert rig.state == NAVIGATE


def test_second_halt_while_halted_is_an_internal_transition() -> None:
    rig = MissionRig()
    to_halted(rig)
    assert rig.mission.halt("e-stop pressed", now=rig.t)
    record = rig.last()
    assert (record.source, record.dest, record.trigger) == (HALTED, HALTED, "halt")
    rig.tick(halted=False)
    assert rig.state == HALTED  # the operator's halt still holds
    assert rig.mission.resume(now=rig.t) and rig.state == NAVIGATE


def test_resume_after_operator_halt_restarts_the_trap_window() -> None:
    rig = MissionRig()
    to_navigate(rig)
    rig.mission.halt("pause", now=rig.t)
    for _ in range(60):
        rig.tick()
    rig.mission.resume(now=rig.t)
    for _ in range(45):
        rig.tick(move=False)
    assert rig.state == NAVIGATE  # 4.5 s since resuming: not trapped yet


# ---------------------------------------------------------------- manual and reset
@pytest.mark.parametrize("state", [s for s in STATES if s != MANUAL])
def test_manual_from_any_state_and_back_to_idle(state: str) -> None:
    rig = MissionRig()
    REACH[state](rig)
    assert rig.mission.manual(now=rig.t) and rig.state == MANUAL
    assert rig.last().source == state
    wanted = MotionCommand(vx=0.4, vy=0.1, yaw_rate=-0.3)
    assert rig.mission.manual_command(wanted, now=rig.t)
    cmd = rig.tick()
    assert (cmd.vx, cmd.vy, cmd.yaw_rate) == (0.4, 0.1, -0.3)
    for _ in range(6):  # older than supervisor.command_timeout_s
        cmd = rig.tick()
    assert cmd.is_zero()
    assert rig.mission.release_manual(now=rig.t) and rig.state == IDLE
    assert rig.mission.start(now=rig.t) and rig.state == LOOK_AROUND


def test_manual_command_is_capped_and_refused_outside_manual() -> None:
    rig = MissionRig()
    assert not rig.mission.manual_command(MotionCommand(vx=1.0), now=rig.t)
    assert rig.mission.health.snapshot()["manual_refused"] == 1
    rig.mission.manual(now=rig.t)
    rig.mission.manual_command(MotionCommand(vx=50.0), now=rig.t)
    cmd = rig.tick()
    assert 0 < rig.mission.limiter.peak_throttle(cmd) <= RoverConfig().limits.throttle_cap + 1e-9


@pytest.mark.parametrize("state", [DONE, FAILED])
def test_reset_from_the_end_states(state: str) -> None:
    rig = MissionRig()
    REACH[state](rig)
    assert rig.mission.reset(now=rig.t) and rig.state == IDLE
    assert rig.mission.start(now=rig.t) and rig.mission.outcome is None


# ---------------------------------------------------------------- refusals and records
@pytest.mark.parametrize(
    ("state", "trigger"),
    [
        (IDLE, "resume"),
        (NAVIGATE, "start"),
        (IDLE, "release_manual"),
        (NAVIGATE, "reset"),
        (MANUAL, "manual"),
        (DONE, "halt"),
        (IDLE, "halt"),
    ],
)
def test_illegal_triggers_are_refused_and_logged(
    state: str, trigger: str, caplog: pytest.LogCaptureFixture
) -> None:
    rig = MissionRig()
    REACH[state](rig)
    before = len(rig.mission.history)
    call = {"halt": lambda: rig.mission.halt("test", now=rig.t)}.get(
        trigger, lambda: getattr(rig.mission, trigger)(now=rig.t)
    )
    with caplog.at_level(logging.WARNING, logger="statemachine.machine"):
        assert call() is False
    assert rig.state == state and len(rig.mission.history) == before
    refusal = rig.mission.refusals[-1]
    assert (refusal.state, refusal.trigger) == (state, trigger)
    assert refusal.why == f"not allowed from {state}"
    assert any(trigger in r.getMessage() and "refused" in r.getMessage() for r in caplog.records)


def test_transitions_are_recorded_for_the_mission_log() -> None:
    rig = MissionRig()
    to_done(rig)
    history = rig.mission.history
    assert history == rig.records  # the listener saw each one as it happened
    assert [(r.source, r.dest, r.trigger) for r in history] == [
        (IDLE, LOOK_AROUND, "start"),
        (LOOK_AROUND, NAVIGATE, "scan_done"),
        (NAVIGATE, TARGET_LOCK, "spot"),
        (TARGET_LOCK, DONE, "succeed"),
    ]
    times = [r.time for r in history]
    assert times == sorted(times) and all(r.reason for r in history)


def test_machine_requires_every_callback() -> None:
    with pytest.raises(ValueError, match="begin_look_around"):
        MissionMachine({"look_around_enabled": lambda ev: True})


# ---------------------------------------------------------------- clock and inputs
def test_clock_is_injected() -> None:
    clock = ManualClock(100.0)
    mission = Mission(RoverConfig(), clock)
    assert mission.start()
    assert mission.last_transition is not None and mission.last_transition.time == 100.0
    clock.sleep(2.5)
    cmd = mission.step(frame(clock.t), Pose(stamp=clock.t), None, False)
    assert cmd.stamp == 102.5 and mission.mission_time() == 2.5
    with pytest.raises(ValueError, match="no clock"):
        Mission(RoverConfig()).start()


@pytest.mark.parametrize(
    ("bad", "needle"),
    [
        (lambda t: frame(t, nav=math.nan), "non-finite"),
        (lambda t: frame(t, nav=1.5), "navigability outside"),
        (lambda t: frame(t, fam=np.full((2, 3), -0.2)), "familiarity outside"),
        (lambda t: {"navigability": [[1.0]]}, "expected Perception"),
    ],
)
def test_bad_perception_is_counted_and_ignored(bad: Callable[[float], Any], needle: str) -> None:
    rig = MissionRig()
    to_navigate(rig)
    for _ in range(20):
        rig.tick(lambda r: bad(r.t))
    assert rig.state == NAVIGATE
    assert rig.mission.health.snapshot()["bad_perception"] == 20
    assert needle in (rig.mission.health.last_error or "")
    assert rig.mission.last_command.is_zero()  # stale: never drives on a bad grid


def test_bad_pose_and_attitude_are_counted() -> None:
    mission = Mission(RoverConfig())
    mission.step(None, Pose(x=math.nan), Attitude(0, 0, math.inf, 0, 0.0), False, now=1.0)
    counters = mission.health.snapshot()
    assert counters["bad_pose"] == 1 and counters["bad_attitude"] == 1


def test_missing_odometry_keeps_the_last_pose() -> None:
    rig = MissionRig()
    to_navigate(rig)
    for _ in range(10):
        rig.tick()
    travelled = rig.mission.mission_distance()
    cmd = rig.mission.step(frame(rig.t + 0.1), None, None, False, now=rig.t + 0.1)
    assert rig.mission.mission_distance() == travelled and cmd.vx > 0


def test_navigate_holds_the_last_mix_then_stops_when_perception_is_stale() -> None:
    rig = MissionRig()
    to_navigate(rig)
    for _ in range(40):
        rig.tick()
    moving = rig.tick()
    assert moving.vx > 0
    held = rig.tick(None)
    assert held.vx == moving.vx and held.source_stamp == moving.source_stamp
    for _ in range(16):
        cmd = rig.tick(None)
    assert cmd.is_zero()


def fast_left(rig: MissionRig) -> Perception:
    return perception(rig.t, nav=[1.0, 1.0, 0.6])


@pytest.mark.parametrize("drive", ["omni_x", "differential"])
def test_commands_stay_within_the_cap_in_every_state(drive: str) -> None:
    config = RoverConfig(
        mixer=Mixer(speed_fraction=1.0, yaw_gain=50.0),
        geometry=Geometry(drive=drive),  # type: ignore[arg-type]
    )
    rig = MissionRig(config)
    peaks = [rig.mission.limiter.peak_throttle(rig.tick(fast_left))]
    to_look_around(rig)
    for source in [fast_left, target_far, target_near]:
        for _ in range(100):
            peaks.append(rig.mission.limiter.peak_throttle(rig.tick(source)))
    cap = config.limits.throttle_cap
    assert max(peaks) <= cap + 1e-9
    if drive == "differential":  # a full-speed turning request: the limiter scaled it to the cap
        assert max(peaks) == pytest.approx(cap)
    assert rig.state == DONE


def test_fixed_familiarity_ablation_reaches_the_mixer() -> None:
    fam = np.array([[0.9, 0.0, 0.0], [0.9, 0.0, 0.0]])
    yaws = {}
    for fixed in (None, 0.3):
        rig = MissionRig(RoverConfig(ablation=Ablation(look_around=False, familiarity_fixed=fixed)))
        rig.mission.start(now=rig.t)
        yaws[fixed] = rig.tick(lambda r: frame(r.t, fam=fam)).yaw_rate
    assert yaws[None] < -0.1 and yaws[0.3] == pytest.approx(0.0, abs=1e-12)


def test_docs_state_table_matches_the_spec() -> None:
    doc = (Path(__file__).resolve().parents[2] / "docs" / "decision.md").read_text()
    for state, commands in COMMANDS.items():
        assert f"| `{state}` | {commands} |" in doc, state
    for t in TRANSITIONS:
        assert f"| `{t['trigger']}` |" in doc, t["trigger"]


def test_a_hold_that_is_not_the_kill_switch_is_no_trap() -> None:
    """An FC link lost for longer than trap.halt_timeout_s holds the rover; nothing blocks."""
    rig = MissionRig()
    to_navigate(rig)
    for _ in range(400):  # 8 s held by another check, well past halt_timeout_s and window_s
        rig.tick(halted=True, proximity=False)
    assert rig.state == HALTED
    rig.tick()  # the hold clears: back to navigate, and the stand-still is not held against it
    assert rig.state == NAVIGATE and rig.last().trigger == "resume"
    for _ in range(10):
        rig.tick()
    assert rig.state == NAVIGATE
    pinned = MissionRig()  # the kill-switch for as long is a trap
    to_navigate(pinned)
    pinned.until(TRAPPED, halted=True, proximity=True)


def test_a_kill_switch_halt_while_driving_marks_the_spot() -> None:
    """Only the kill-switch marks the trail: another check's hold blocks no way."""
    rig = MissionRig()
    to_navigate(rig)
    for _ in range(20):
        rig.tick()
    assert rig.mission.last_command.vx > 0
    rig.tick(halted=True, proximity=False)
    assert rig.mission.trail.marks == 0
    rig.tick()
    for _ in range(30):
        rig.tick()
    rig.tick(halted=True, proximity=True)
    assert rig.state == HALTED and rig.mission.trail.marks == 1
