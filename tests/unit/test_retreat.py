"""Retreat recovery: the way back along the trail, the behaviour, and the mission using it."""

from __future__ import annotations

import math

from support.mission import MissionRig

from hal.types import MotionCommand, wrap_angle
from rover_fw.config.schema import RoverConfig
from statemachine.retreat import ARRIVED_M, Retreat
from statemachine.settings import Trail as TrailSettings
from statemachine.settings import Trap
from statemachine.table import LOOK_AROUND, NAVIGATE, TRAPPED
from statemachine.trail import Trail

ON = Trap(retreat_after_traps=3, retreat_radius_m=1.0, retreat_distance_m=3.0)


def trail_in_then_pocket() -> Trail:
    """East along y = 0 for 5 m, then turning round in a pocket at (5, 0)."""
    trail = Trail(TrailSettings(spacing_m=0.1))
    for k in range(51):
        trail.add(0.1 * k, 0.0)
    for a in range(0, 360, 20):  # circles of 0.3 m in the pocket
        trail.add(5.0 + 0.3 * math.cos(math.radians(a)), 0.3 * math.sin(math.radians(a)))
    trail.add(5.1, 0.2)
    return trail


def test_the_way_back_leaves_the_pocket_out_and_ends_the_distance_away() -> None:
    trail = trail_in_then_pocket()
    way = trail.way_back(3.0, 1.0)
    here = trail.position
    assert here is not None
    # starts where the rover entered the pocket, within 1 m, on the way in (y = 0)
    assert math.dist(way[0], here) <= 1.0 and way[0][1] == 0.0
    assert all(y == 0.0 for _, y in way)  # none of the circling in the pocket
    xs = [x for x, _ in way]
    assert xs == sorted(xs, reverse=True)  # newest first: back west
    assert math.dist(way[-1], here) >= 3.0 > math.dist(way[-2], here)


def test_no_way_back_before_the_rover_was_that_far_away() -> None:
    trail = Trail(TrailSettings())
    assert trail.way_back(3.0, 1.0) == []
    for k in range(20):
        trail.add(0.1 * k, 0.0)
    assert trail.way_back(3.0, 1.0) == []
    assert trail.way_back(1.5, 1.0) != []


def test_three_traps_in_one_spot_pin_the_rover_and_one_elsewhere_does_not() -> None:
    trail = trail_in_then_pocket()
    retreat = Retreat(ON, trail, omni=True)
    assert not retreat.trapped() and not retreat.trapped()
    assert retreat.trapped()  # the third trap within 1 m of the others
    retreat.forget()
    assert not retreat.trapped()
    trail.add(2.0, 0.0)  # a trap 3 m away breaks the run
    assert not retreat.trapped()
    trail.add(5.0, 0.0)
    assert not retreat.trapped() and not retreat.trapped()
    assert retreat.trapped()
    assert not Retreat(Trap(), trail, omni=True).enabled  # off by default


def drive(retreat: Retreat, trail: Trail, yaw: float, seconds: float) -> tuple[str, float]:
    """Integrate the retreat's commands on a point robot at 10 Hz; (reason, yaw) at the end."""
    x, y = trail.position or (0.0, 0.0)
    for k in range(round(seconds / 0.1)):
        step = retreat.update(0.1 * k, yaw)
        if step.done:
            return step.reason, yaw
        c = step.command
        x += (c.vx * math.cos(yaw) - c.vy * math.sin(yaw)) * 0.1
        y += (c.vx * math.sin(yaw) + c.vy * math.cos(yaw)) * 0.1
        yaw = wrap_angle(yaw + c.yaw_rate * 0.1)
        trail.add(x, y)
        assert abs(y) < 0.5  # never far off the way it came in
    return "", yaw


def test_the_retreat_turns_round_and_drives_back_along_the_trail() -> None:
    trail = trail_in_then_pocket()
    retreat = Retreat(ON, trail, omni=True)
    way = trail.way_back(3.0, 1.0)
    pocket = trail.position
    retreat.begin(0.0)
    assert trail.marks == 1  # the pocket is marked
    first = retreat.update(0.0, 0.0)  # facing east, the way back is west: turn first
    assert first.command.vx == 0.0 and first.command.vy == 0.0 and first.command.yaw_rate != 0
    reason, yaw = drive(retreat, trail, 0.0, 30.0)
    assert "retreated along the trail" in reason and not retreat.active
    assert trail.position is not None and math.dist(trail.position, way[-1]) < ARRIVED_M + 0.05
    assert abs(wrap_angle(yaw - math.pi)) < math.radians(30)  # facing the way it drove
    # from where it ended, the way back into the pocket reads blocked, the way on does not
    assert pocket is not None and trail.position is not None
    into = math.atan2(pocket[1] - trail.position[1], pocket[0] - trail.position[0])
    assert trail.blocked([into, into + math.pi]).tolist() == [1.0, 0.0]


def test_a_differential_base_drives_back_along_its_axis() -> None:
    trail = trail_in_then_pocket()
    retreat = Retreat(ON, trail, omni=False)
    retreat.begin(0.0)
    steps = [retreat.update(0.1 * k, math.pi) for k in range(3)]
    assert all(s.command.vy == 0.0 for s in steps) and steps[-1].command.vx > 0


def test_a_kill_switch_halt_or_the_timeout_ends_it() -> None:
    retreat = Retreat(ON, trail_in_then_pocket(), omni=True)
    retreat.begin(0.0)
    retreat.block()
    step = retreat.update(1.0, math.pi)
    assert step.done and "halted by the kill-switch" in step.reason and step.command.is_zero()
    retreat.begin(2.0)
    assert not retreat.update(2.0 + ON.retreat_timeout_s - 0.1, math.pi).done
    assert "timed out" in retreat.update(2.0 + ON.retreat_timeout_s, math.pi).reason


# ---------------------------------------------------------------- in the mission
class Plane:
    """A point rover on open floor: the command moves it in x, y; ``stuck`` it only turns."""

    def __init__(self) -> None:
        self.x = self.y = self.yaw = self.distance = 0.0
        self.stuck = False

    def move(self, command: MotionCommand, dt: float) -> None:
        self.yaw = wrap_angle(self.yaw + command.yaw_rate * dt)
        if self.stuck:
            return
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        self.x += (command.vx * c - command.vy * s) * dt
        self.y += (command.vx * s + command.vy * c) * dt
        self.distance += math.hypot(command.vx, command.vy) * dt


def test_the_mission_retreats_after_the_third_trap_in_one_spot() -> None:
    plane = Plane()
    rover = MissionRig(RoverConfig(trap=ON), world=plane, idle_ticks=0)
    assert rover.mission.start(now=rover.t)
    rover.until(NAVIGATE, limit=200)
    rover.until(lambda rig: math.hypot(plane.x, plane.y) > 4.0, limit=200)  # out on the floor
    plane.stuck = True  # then it stalls at one spot: the distance rule, three times
    pocket = (plane.x, plane.y)
    for trap in range(3):
        rover.until(TRAPPED, limit=200)
        plane.stuck = trap < 2
        rover.until(LOOK_AROUND, limit=200)
        reason = rover.last().reason
        assert ("retreated along the trail" in reason) == (trap == 2), reason
        rover.until(NAVIGATE, limit=200)
    assert math.dist(pocket, (plane.x, plane.y)) >= ON.retreat_distance_m - 0.2
