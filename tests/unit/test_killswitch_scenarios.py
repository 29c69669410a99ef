"""The LiDAR kill-switch in the simulated world: each cause of a body contact, as a scenario.

Issue #12 reported wall contacts with the kill-switch on. A sweep of lockstep scenarios
(docs/safety.md, "Contacts") found the cause: an obstacle inside a turn (a post, a door
jamb) lies outside the straight corridor until the body is a few centimetres from it, so
the halt came too late and the rover coasted in. The other suspects (sliding along a wall
with lateral motion, driving sideways into one, turning next to walls and in corners)
were clean and stay so here. Each scenario drives the real supervisor with the halted
state's behaviour (zero while halted, the command again on resume) and counts contacts.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from support.killswitch import KillSwitchRig, on_turn

from hal.types import LaserScan, MotionCommand, Pose, WheelCommand
from rover_fw.config.schema import RoverConfig
from rover_fw.runtime.failsafes import (
    BodyMotion,
    CorridorGeometry,
    LidarProximity,
    Observation,
    ScanView,
)
from rover_fw.runtime.failsafes.lidar import corridor_hits
from sim_hal.world.world import World

START = (-1.0, -1.0)


def drive(world: World, command: MotionCommand, seconds: float) -> tuple[int, int]:
    """Contacts and LiDAR halts while the halted state's driver repeats ``command``."""
    rig = KillSwitchRig(world)
    contacts = rig.drive(command, seconds)
    return contacts, rig.halts


@pytest.mark.parametrize(
    ("speed", "yaw_rate", "turned_deg", "sideways"),
    [(1.0, 1.5, 150.0, False), (1.4, 1.5, 90.0, False), (1.4, 1.5, 90.0, True)],
)
def test_a_post_inside_a_turn_stops_the_rover_short(
    speed: float, yaw_rate: float, turned_deg: float, sideways: bool
) -> None:
    px, py = on_turn(speed, yaw_rate, turned_deg, inset=0.1)
    with World.open_floor((6.0, 6.0), backend="tiny") as world:
        # sideways: the same turn with the body's right side leading (omni base)
        world.set_robot_pose(*START, math.pi / 2 if sideways else 0.0)
        world.add_prop("box", START[0] + px, START[1] + py, size=(0.05, 0.05, 1.0))
        command = (
            MotionCommand(vy=-speed, yaw_rate=yaw_rate)
            if sideways
            else MotionCommand(vx=speed, yaw_rate=yaw_rate)
        )
        contacts, halts = drive(world, command, 3.0)
    assert halts > 0 and contacts == 0


@pytest.mark.parametrize("pull", [0.1, 0.5])
def test_sliding_along_a_wall_with_a_lateral_pull_never_touches_it(pull: float) -> None:
    with World.open_floor((6.0, 6.0), backend="tiny") as world:
        world.set_robot_pose(START[0], 3.0 - 0.35, 0.0)  # 13 cm from the north wall
        contacts, halts = drive(world, MotionCommand(vx=1.0, vy=pull), 2.0)
    assert halts > 0 and contacts == 0


def test_driving_sideways_into_a_wall_stops_short() -> None:
    with World.open_floor((6.0, 6.0), backend="tiny") as world:
        world.set_robot_pose(START[0], 2.0, 0.0)
        contacts, halts = drive(world, MotionCommand(vy=1.0), 2.0)
        gap = 3.0 - world.robot_pose().y - RoverConfig().geometry.robot_radius_m
    assert halts > 0 and contacts == 0 and gap > 0.1


def test_rotating_in_a_corner_and_next_to_a_post_never_touches() -> None:
    with World.open_floor((6.0, 6.0), backend="tiny") as world:
        world.set_robot_pose(2.74, 2.74, 0.0)  # 4 cm from both walls
        world.add_prop("box", 2.74 - 0.26, 2.74 - 0.26, size=(0.05, 0.05, 1.0))
        contacts, halts = drive(world, MotionCommand(yaw_rate=1.5), 2.0)
    assert contacts == 0 and halts == 0  # a turn in place sweeps only the body


GEOMETRY = CorridorGeometry(radius=0.27, halt_distance=0.35, brake_decel=2.0, spin_radius=0.2)


def test_the_arc_of_a_turn_is_swept_as_well_as_the_straight_band() -> None:
    inside_the_turn = np.array([on_turn(1.0, 1.5, 80.0, inset=0.0)])  # about (0.66, 0.55)
    straight = BodyMotion(1.0, 0.0, 0.0)
    turning = BodyMotion(1.0, 0.0, 1.5)
    assert corridor_hits(inside_the_turn, straight, GEOMETRY, reach=0.7) is None
    hit = corridor_hits(inside_the_turn, turning, GEOMETRY, reach=0.7)
    assert hit is not None and hit.nearest_ahead == pytest.approx(math.radians(80.0) / 1.5)
    mirrored = BodyMotion(1.0, 0.0, -1.5)  # the other way round: the point is off its arc
    assert corridor_hits(inside_the_turn, mirrored, GEOMETRY, reach=0.7) is None


def test_the_scan_age_includes_the_revolution_it_took() -> None:
    check = LidarProximity(GEOMETRY)
    ahead = np.array([[0.85, 0.0]])  # inside R + reach at 1 m/s
    reaches = []
    for stamp in (10.0, 10.1):  # a revolution of 0.1 s, ranges from its start
        scan = LaserScan(np.zeros(1), np.ones(1), stamp)
        obs = Observation(
            now=stamp,
            period=0.02,
            lidar_present=True,
            scan=ScanView(scan, ahead, 1.0),
            command=WheelCommand.stop(stamp),  # a command is there; motion says which
            motion=BodyMotion(1.0, 0.0, 0.0),
            pose=Pose(stamp=stamp),
        )
        finding = check.check(obs)
        assert finding is not None
        reaches.append(finding.details["reach_m"])
    assert reaches[1] - reaches[0] == pytest.approx(0.1)  # 1 m/s x the 0.1 s revolution
