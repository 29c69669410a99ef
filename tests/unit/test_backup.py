"""Back-up recovery: the behaviour on its own, and the mission backing out of a trap."""

from __future__ import annotations

import math

import pytest
from support.grids import perception
from support.mission import MissionRig

from hal.perception import Perception
from rover_fw.config.schema import RoverConfig
from statemachine.backup import BackUp, away_from
from statemachine.settings import Trap
from statemachine.table import HALTED, LOOK_AROUND, NAVIGATE, TRAPPED


def test_away_from_reverses_the_blocked_translation() -> None:
    assert away_from(0.6, 0.0, omni=True) == pytest.approx((-1.0, 0.0))
    assert away_from(0.3, 0.4, omni=True) == pytest.approx((-0.6, -0.8))
    assert away_from(0.3, 0.4, omni=False) == (-1.0, 0.0)  # a differential base cannot slide
    assert away_from(-0.2, 0.0, omni=False) == (1.0, 0.0)
    assert away_from(0.0, 0.0, omni=True) is None  # a pure turn has nothing to undo
    assert away_from(0.0, 0.5, omni=False) is None


def test_backs_up_the_set_distance_at_the_set_speed() -> None:
    b = BackUp(Trap(backup_distance_m=0.3, backup_speed_m_s=0.2, backup_timeout_s=5.0))
    b.begin(10.0, 2.0, (-1.0, 0.0))
    step = b.update(10.1, 2.0)
    assert not step.done and step.command.vx == pytest.approx(-0.2) and step.command.vy == 0.0
    assert b.update(11.0, 2.29).done is False
    done = b.update(11.5, 2.31)
    assert done.done and done.command.is_zero() and "backed up 0.31 m" in done.reason
    assert not b.active


def test_a_blocked_back_up_ends_at_its_timeout() -> None:
    b = BackUp(Trap(backup_distance_m=0.3, backup_timeout_s=2.0))
    b.begin(0.0, 5.0, (0.0, 1.0))
    assert b.update(1.9, 5.05).command.vy > 0
    step = b.update(2.0, 5.05)
    assert step.done and "timed out" in step.reason and "0.05 m" in step.reason


def test_zero_distance_switches_it_off() -> None:
    assert not BackUp(Trap(backup_distance_m=0.0)).enabled
    assert BackUp(Trap()).enabled


# ---------------------------------------------------------------- in the mission
def open_floor(rig: MissionRig) -> Perception:
    return perception(rig.t, nav=0.8)


def new_rover(config: RoverConfig | None = None) -> MissionRig:
    """A mission on open floor, started by the test at t = 0 (no idle tick first)."""
    return MissionRig(config, view=open_floor, idle_ticks=0)


def navigating_forward(rover: MissionRig) -> None:
    assert rover.mission.start(now=rover.t)
    rover.until(NAVIGATE)
    for _ in range(20):  # turn to C0, then drive
        rover.tick()
    assert rover.mission.last_command.vx > 0.3


def bump(rover: MissionRig, times: int) -> None:
    """Halted ``times`` times: 0.6 s each, driving 0.3 s between (resume, then two ticks)."""
    for _ in range(times):
        for _ in range(6):
            rover.tick(halted=True)
            if rover.mission.state == TRAPPED:
                return
        for _ in range(3):
            rover.tick()


def test_bumping_into_an_obstacle_backs_away_then_looks_around() -> None:
    rover = new_rover()
    navigating_forward(rover)
    blocked = rover.mission.last_command
    halts = RoverConfig().trap.max_halts
    bump(rover, halts)
    trap = rover.mission.last_transition
    assert trap is not None and (trap.dest, trap.trigger) == (TRAPPED, "trap")
    assert f"halted {halts} times" in trap.reason
    settle = RoverConfig().trap.settle_s
    first = [rover.tick() for _ in range(round(settle / 0.1) - 1)]
    assert all(c.is_zero() for c in first)  # stands still first
    backing = rover.tick()
    speed = RoverConfig().trap.backup_speed_m_s
    assert math.hypot(backing.vx, backing.vy) == pytest.approx(speed)
    # straight back against the blocked motion, no turn
    assert backing.vx * blocked.vx + backing.vy * blocked.vy < 0 and backing.yaw_rate == 0.0
    start = rover.distance
    rover.until(LOOK_AROUND, limit=60)
    recover = rover.mission.last_transition
    assert recover is not None and recover.trigger == "recover" and "backed up" in recover.reason
    assert rover.distance - start == pytest.approx(RoverConfig().trap.backup_distance_m, abs=0.03)


def start_backing_up(rover: MissionRig) -> None:
    navigating_forward(rover)
    bump(rover, 3)
    for _ in range(round(RoverConfig().trap.settle_s / 0.1) + 1):
        rover.tick()
    assert rover.mission.backup.active and rover.tick().vx < 0


def test_a_kill_switch_halt_ends_the_back_up_and_the_look_around_starts() -> None:
    rover = new_rover()
    start_backing_up(rover)
    # something behind it as well: the kill-switch halts the back-up for 0.5 s
    for _ in range(5):
        rover.tick(halted=True)
    assert rover.mission.state == HALTED and rover.mission.halted_from == TRAPPED
    rover.until(LOOK_AROUND, limit=10)
    recover = rover.mission.last_transition
    assert recover is not None and recover.trigger == "recover"
    assert "back-up halted by the kill-switch" in recover.reason
    assert not rover.mission.backup.active
    # no back-up command after the halt: only the turn in place of the look-around
    assert all(c.vx == 0.0 and c.vy == 0.0 for c in rover.commands[-3:])


def test_another_hold_during_the_back_up_pauses_it_and_the_timeout_still_ends_it() -> None:
    rover = new_rover()
    start_backing_up(rover)
    # an FC link lost, say: not the way behind, so the back-up goes on after it
    for _ in range(round(RoverConfig().trap.backup_timeout_s / 0.1) + 5):
        rover.tick(halted=True, proximity=False)
    assert rover.mission.state == HALTED and rover.mission.halted_from == TRAPPED
    rover.until(LOOK_AROUND, limit=10)
    assert "timed out" in (rover.mission.last_transition.reason or "")  # type: ignore[union-attr]


def test_a_trap_without_halts_does_not_back_up() -> None:
    rover = new_rover()
    navigating_forward(rover)
    rover.until(TRAPPED, move=False)  # the wheels spin in place: the distance rule
    assert "travelled" in rover.mission.last_transition.reason  # type: ignore[union-attr]
    rover.until(LOOK_AROUND, limit=10)
    assert all(c.vx == 0.0 and c.vy == 0.0 for c in rover.commands[-5:])
    assert "backed up" not in rover.mission.last_transition.reason  # type: ignore[union-attr]


def test_back_up_off_recovers_as_before() -> None:
    rover = new_rover(RoverConfig(trap=Trap(backup_distance_m=0.0)))
    navigating_forward(rover)
    bump(rover, 3)
    rover.until(LOOK_AROUND, limit=20)
    assert all(c.vx == 0.0 and c.vy == 0.0 for c in rover.commands[-5:])
