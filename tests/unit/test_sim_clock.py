"""Simulated time: free-running and loop-driven sleeps, no sleep that hangs, the sim loop."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator

import pytest
from support import wait_until

from hal.registry import build_device
from rover_fw.config import load_config_text
from sim_hal.clock import SimClock
from sim_hal.world import World
from sim_hal.world.loop import SimLoop


@pytest.fixture(scope="module")
def world() -> Iterator[World]:
    with World.open_floor((8.0, 8.0), backend="tiny") as w:
        yield w


def test_free_running_sleep_advances_time_at_once() -> None:
    clock = SimClock()
    assert clock.now() == 0.0 and not clock.driven
    clock.sleep(2.5)
    clock.sleep(0.0)
    clock.sleep(-1.0)
    assert clock.now() == 2.5
    clock.wait_until(4.0)
    assert clock.now() == 4.0
    clock.wait_until(1.0)  # the past: no-op
    assert clock.now() == 4.0


def test_time_never_goes_back() -> None:
    clock = SimClock(start=10.0)
    assert clock.advance(0.5) == 10.5
    with pytest.raises(ValueError, match="forward"):
        clock.advance(-0.1)
    with pytest.raises(ValueError, match="stall_timeout_s"):
        SimClock(stall_timeout_s=0)


def test_driven_sleep_waits_for_the_driver() -> None:
    clock = SimClock()
    clock.attach()
    woke: list[float] = []
    sleeper = threading.Thread(target=lambda: (clock.sleep(1.0), woke.append(clock.now())))
    sleeper.start()
    wait_until(
        lambda: clock.waiting == 1, timeout=5.0, what="the sleeper to block on the sim clock"
    )
    for _ in range(5):
        clock.advance(0.1)
    assert not woke  # only 0.5 s of simulated time so far
    for _ in range(5):
        clock.advance(0.1)
    sleeper.join(5.0)
    assert woke and woke[0] == pytest.approx(1.0)
    assert clock.stalls == 0  # woken by the tenth step, not by the stall timeout
    clock.detach()


def test_a_stalled_driver_cannot_hang_a_sleeper() -> None:
    clock = SimClock(stall_timeout_s=0.2)
    clock.attach()
    clock.sleep(10.0)  # nobody advances: returns after the stall timeout
    assert clock.stalls == 1 and clock.now() == 0.0
    clock.detach()


def test_detach_releases_sleepers_into_free_running() -> None:
    clock = SimClock(stall_timeout_s=30.0)
    clock.attach()
    done = threading.Event()
    sleeper = threading.Thread(target=lambda: (clock.sleep(3.0), done.set()))
    sleeper.start()
    wait_until(
        lambda: clock.waiting == 1, timeout=5.0, what="the sleeper to block on the sim clock"
    )
    clock.detach()
    sleeper.join(5.0)
    assert done.is_set() and clock.now() == pytest.approx(3.0) and clock.stalls == 0


def test_registry_builds_the_sim_clock_and_reuses_a_given_one() -> None:
    clock = build_device("clock", "sim")
    assert isinstance(clock, SimClock)
    assert build_device("clock", "sim", clock=clock) is clock
    config = load_config_text("sim:\n  clock_stall_timeout_s: 0.7\n")
    assert build_device("clock", "sim", config=config).stall_timeout_s == 0.7


def test_loop_keeps_world_and_clock_in_step(world: World) -> None:
    world.set_robot_pose(0.0, 0.0, 0.0)
    clock = SimClock(start=world.time)
    seen: list[float] = []
    loop = SimLoop(world, clock, velocity=lambda: (0.5, 0.0, 0.0), time_step_s=0.01)
    loop.add_hook(seen.append)
    loop.run_for(2.0)
    assert loop.steps == 200 and len(seen) == 200
    assert clock.now() == pytest.approx(world.time) and seen[-1] == clock.now()
    assert world.robot_pose().x == pytest.approx(1.0)


def test_loop_reads_motor_rpm(world: World) -> None:
    from hal.kinematics import Drive

    world.set_robot_pose(0.0, 0.0, 0.0)
    drive = Drive(world.config.geometry)
    rpm = drive.rim_to_motor_rpm(drive.kinematics.to_wheels(0.0, 0.0, 1.0))
    loop = SimLoop(world, SimClock(), motor_rpm=lambda: rpm, time_step_s=0.01)
    loop.run_for(0.5)
    assert world.robot_pose().yaw == pytest.approx(0.5)
    with pytest.raises(ValueError, match="either"):
        SimLoop(world, SimClock(), velocity=lambda: (0, 0, 0), motor_rpm=lambda: rpm)


def test_a_failing_source_or_hook_is_counted_and_time_goes_on(world: World) -> None:
    world.set_robot_pose(0.0, 0.0, 0.0)

    def broken() -> tuple[float, float, float]:
        raise RuntimeError("ESC model crashed")

    def bad_hook(t: float) -> None:
        raise ValueError(f"hook at {t}")

    clock = SimClock()
    loop = SimLoop(world, clock, velocity=broken, time_step_s=0.05)
    loop.add_hook(bad_hook)
    loop.run_for(0.5)
    assert loop.steps == 10 and loop.source_errors == 10 and loop.hook_errors == 10
    assert clock.now() == pytest.approx(0.5)
    assert world.robot_pose().x == 0.0


def test_threaded_loop_drives_sleepers_and_stops(world: World) -> None:
    world.set_robot_pose(0.0, 0.0, 0.0)
    clock = SimClock()
    loop = SimLoop(world, clock, time_step_s=0.01, real_time_factor=0.0)
    with loop.start(duration_s=30.0):
        assert clock.driven
        clock.sleep(0.5)  # woken by the loop, not by itself
        assert clock.now() >= 0.5
    assert not loop.running() and not clock.driven
    stopped_at = clock.now()
    assert 0.5 <= stopped_at <= 30.0 + 1e-6


def test_a_loop_behind_its_pace_drops_the_backlog_instead_of_bursting(world: World) -> None:
    loop = SimLoop(world, SimClock(), time_step_s=0.01, real_time_factor=1.0)
    stalled = time.monotonic() - 10.0  # a render held the loop for 10 s
    origin = loop._pace(stalled, 0.01)
    assert loop.behind_steps == 1
    assert origin > stalled + 9.0  # the next steps are paced from now, not stepped at once
    assert loop._pace(origin, 0.01) == origin  # on pace again: the origin stays


def test_paced_loop_counts_late_steps_without_timing_asserts(world: World) -> None:
    clock = SimClock()
    loop = SimLoop(world, clock, time_step_s=0.01, real_time_factor=50.0)
    loop.run_for(0.2, pace=True)
    assert loop.steps == 20 and loop.behind_steps >= 0
    with pytest.raises(ValueError, match="real_time_factor"):
        SimLoop(world, clock, real_time_factor=-1.0)
