"""Scripted missions: a ray-cast 2-D world makes the Perception grids, a fake clock drives time.

The world is deliberately crude (wall distance -> navigability per tile column,
target bearing and range -> target score), but it closes the loop: the
mission's commands move the rover, the rover's pose changes what it sees.
Perception arrives at 5 Hz with 0.1 s of latency, as from a slow pipeline.
Set ROVER_FW_PLOT_DIR to keep the look-around plots (docs/images holds one).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
from support.mission import MissionRig

from hal.perception import Perception
from hal.types import MotionCommand, wrap_angle
from rover_fw.config.schema import RoverConfig
from rover_fw.runtime.look_around_plot import plot_look_around
from statemachine.angles import column_bearings, difference
from statemachine.settings import Ablation
from statemachine.table import DONE, FAILED, HALTED, LOOK_AROUND, NAVIGATE, TRAPPED

Point = tuple[float, float]
Wall = tuple[Point, Point]
DT = 0.1


def box(x0: float, y0: float, x1: float, y1: float) -> list[Wall]:
    return [((x0, y0), (x1, y0)), ((x1, y0), (x1, y1)), ((x1, y1), (x0, y1)), ((x0, y1), (x0, y0))]


def ray(x: float, y: float, heading: float, walls: list[Wall], far: float = 12.0) -> float:
    """Distance along ``heading`` to the first wall (``far`` if none)."""
    dx, dy = math.cos(heading), math.sin(heading)
    best = far
    for (ax, ay), (bx, by) in walls:
        ex, ey = bx - ax, by - ay
        den = dx * ey - dy * ex
        if abs(den) < 1e-12:
            continue
        t = ((ax - x) * ey - (ay - y) * ex) / den
        u = ((ax - x) * dy - (ay - y) * dx) / den
        if t > 0 and 0 <= u <= 1:
            best = min(best, t)
    return best


def clearance(x: float, y: float, walls: list[Wall]) -> float:
    """Distance from (x, y) to the nearest wall segment."""
    best = math.inf
    for (ax, ay), (bx, by) in walls:
        ex, ey = bx - ax, by - ay
        s = max(0.0, min(1.0, ((x - ax) * ex + (y - ay) * ey) / (ex * ex + ey * ey)))
        best = min(best, math.hypot(x - ax - s * ex, y - ay - s * ey))
    return best


@dataclass
class World:
    walls: list[Wall]
    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0
    target: Point | None = None
    radius: float = 0.22
    distance: float = 0.0
    hfov: float = math.radians(90.0)
    trail: list[Point] = field(default_factory=list)

    def perceive(self, stamp: float) -> Perception:
        bearings = column_bearings(3, self.hfov)
        half = self.hfov / 6.0
        near, far, tnear, tfar = [], [], [], []
        for b in bearings:
            look = self.yaw + float(b)
            d = float(
                np.mean([ray(self.x, self.y, look + o, self.walls) for o in (-half, 0, half)])
            )
            near.append(np.clip((d - 0.8) / 1.2, -1, 1))
            far.append(np.clip((d - 2.0) / 2.0, -1, 1))
            tn, tf = -0.5, -0.5
            if self.target is not None:
                tx, ty = self.target[0] - self.x, self.target[1] - self.y
                rng, bearing = math.hypot(tx, ty), math.atan2(ty, tx)
                visible = rng < ray(self.x, self.y, bearing, self.walls)
                if visible and abs(difference(bearing, look)) <= half:
                    tn, tf = (0.6, 0.2) if rng <= 1.5 else (-0.3, 0.5)
            tnear.append(tn)
            tfar.append(tf)
        return Perception(
            navigability=np.array([near, far]),
            target=np.array([tnear, tfar]),
            familiarity=np.zeros((2, 3)),
            std=np.full((2, 3), 40.0),
            stamp=stamp,
        )

    def move(self, cmd: MotionCommand, dt: float) -> None:
        """Integrate the body velocity; a move into a wall does not happen (the rover is stuck)."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        nx = self.x + (cmd.vx * c - cmd.vy * s) * dt
        ny = self.y + (cmd.vx * s + cmd.vy * c) * dt
        if clearance(nx, ny, self.walls) > self.radius:
            self.distance += math.hypot(nx - self.x, ny - self.y)
            self.x, self.y = nx, ny
        self.yaw = wrap_angle(self.yaw + cmd.yaw_rate * dt)
        self.trail.append((self.x, self.y))


class SlowPipeline:
    """5 Hz perception with 0.1 s latency: captured on even ticks, delivered on the next."""

    def __init__(self, world: World) -> None:
        self.world = world
        self.pending: Perception | None = None

    def __call__(self, rig: MissionRig) -> Perception | None:
        if round(rig.t / DT) % 2 == 0:
            self.pending = self.world.perceive(rig.t)
            return None
        frame, self.pending = self.pending, None
        return frame


def run_in(world: World, config: RoverConfig | None = None) -> MissionRig:
    """The mission driving the rover through ``world``, seeing it through a slow pipeline."""
    return MissionRig(config, world=world, view=SlowPipeline(world), dt=DT)


def degrees_between(a: float, b: float) -> float:
    return abs(math.degrees(difference(a, b)))


def keep_plot(run: MissionRig, name: str, title: str, tmp_path: Path) -> Path:
    result = run.mission.last_look_around
    assert result is not None
    folder = Path(os.environ.get("ROVER_FW_PLOT_DIR", tmp_path))
    out = plot_look_around(result, folder / name, title=f"{title}\n{' -> '.join(run.triggers())}")
    assert out.read_bytes()[:4] == b"\x89PNG"
    return out


# ---------------------------------------------------------------- dead end
def dead_end() -> World:
    """A 2 m wide corridor from x=-1.5 to x=6, closed at both ends; the rover starts near -x."""
    return World(walls=box(-1.5, -1.0, 6.0, 1.0), x=0.0, y=0.0, yaw=0.4)


def test_dead_end_is_trapped_and_a_look_around_finds_a_new_heading(tmp_path: Path) -> None:
    run = run_in(dead_end())
    assert run.mission.start()
    run.until(NAVIGATE, seconds=15)
    first_goal = run.mission.heading_goal
    assert first_goal is not None and degrees_between(first_goal, 0.0) < 25  # the long way

    run.until(TRAPPED, seconds=60)
    trap = run.mission.last_transition
    assert trap is not None and trap.trigger == "trap" and "travelled" in trap.reason
    assert run.world.x > 4.0  # it drove into the dead end
    trap_heading = run.world.yaw
    assert degrees_between(trap_heading, 0.0) < 30

    run.until(LOOK_AROUND, seconds=2)
    run.until(NAVIGATE, seconds=15)
    result = run.mission.last_look_around
    assert result is not None and result.complete
    assert result.trap_heading == pytest.approx(trap_heading, abs=0.05)
    new_goal = run.mission.heading_goal
    assert new_goal is not None and degrees_between(new_goal, trap_heading) > 120
    keep_plot(run, "look_around_dead_end.png", "recovery look-around in a dead end", tmp_path)

    x_at_recovery = run.world.x
    for _ in range(100):
        run.tick()
    assert run.world.x < x_at_recovery - 1.5  # driving back out of the dead end
    assert run.triggers() == ["start", "scan_done", "trap", "recover", "scan_done"]


def test_without_look_around_the_dead_end_fails_the_mission() -> None:
    run = run_in(dead_end(), RoverConfig(ablation=Ablation(look_around=False)))
    run.world.yaw = 0.0
    run.mission.start()
    run.until(FAILED, seconds=60)
    assert run.triggers() == ["start", "trap", "recover"]
    assert run.mission.outcome is not None and "recovering from trap" in run.mission.outcome


# ---------------------------------------------------------------- target during look-around
def test_target_seen_during_look_around_is_locked_and_reached(tmp_path: Path) -> None:
    target = (3.0 * math.cos(math.radians(120)), 3.0 * math.sin(math.radians(120)))
    run = run_in(World(walls=box(-5, -5, 5, 5), target=target))
    assert run.mission.start()
    run.until(lambda r: r.state != LOOK_AROUND, seconds=15)
    spot = run.mission.last_transition
    assert spot is not None and spot.trigger == "spot" and "during look-around" in spot.reason
    assert spot.time > 1.0  # not at the start: it came into view as the rover turned
    result = run.mission.last_look_around
    assert result is not None and not result.complete
    assert result.candidates[0].target
    assert degrees_between(result.candidates[0].heading, math.radians(120)) < 30
    keep_plot(run, "look_around_target.png", "target seen during the initial look-around", tmp_path)

    run.until(DONE, seconds=30)
    assert run.triggers() == ["start", "spot", "succeed"]
    rng = math.hypot(target[0] - run.world.x, target[1] - run.world.y)
    assert rng <= 1.6 and run.world.distance > 1.0
    assert run.tick().is_zero()


# ---------------------------------------------------------------- halt and resume
def corridor() -> World:
    return World(walls=box(-2.0, -1.5, 40.0, 1.5))


def test_halt_and_resume_mid_navigation() -> None:
    run = run_in(corridor())
    run.mission.start()
    run.until(NAVIGATE, seconds=15)
    for _ in range(30):
        run.tick()
    assert run.mission.state == NAVIGATE and run.mission.last_command.vx > 0.3

    # the supervisor halts for 1 s (shorter than trap.halt_timeout_s)
    x_halt = run.world.x
    run.halted = True
    commands = [run.tick() for _ in range(10)]
    assert run.mission.state == HALTED and run.mission.halted_from == NAVIGATE
    assert all(c.is_zero() for c in commands)
    assert run.world.x == x_halt
    run.halted = False
    run.tick()
    assert run.mission.state == NAVIGATE
    for _ in range(30):
        run.tick()
    assert run.world.x > x_halt + 1.0

    # the operator pauses for 8 s (longer than the trap window) and resumes
    assert run.mission.halt("GCS pause")
    for _ in range(80):
        assert run.tick().is_zero()
    assert run.mission.state == HALTED
    assert run.mission.resume()
    x_resume = run.world.x
    for _ in range(30):
        run.tick()
    assert run.mission.state == NAVIGATE and run.world.x > x_resume + 1.0

    assert run.triggers() == ["start", "scan_done", "halt", "resume", "halt", "resume"]
    reasons = [r.reason for r in run.mission.history]
    assert reasons[2] == "supervisor halt asserted" and reasons[4] == "GCS pause"


def test_halt_held_too_long_is_a_trap_and_the_rover_turns_elsewhere() -> None:
    run = run_in(corridor())
    run.mission.start()
    run.until(NAVIGATE, seconds=15)
    for _ in range(20):
        run.tick()
    run.halted = True  # something stands in the way and stays there
    run.until(TRAPPED, seconds=5)
    assert "proximity halt asserted" in run.mission.history[-1].reason
    run.halted = False
    run.until(LOOK_AROUND, seconds=2)
    assert run.triggers()[-3:] == ["halt", "trap", "recover"]
