"""Rays cast in legs find what one long ray finds, and a face on a leg's end."""

from __future__ import annotations

import math

import numpy as np

from rover_fw.cli.bench_table import BUNDLED_MAP
from sim_hal.world import OccupancyMap, World
from sim_hal.world.occupancy import OCCUPIED
from sim_hal.world.rays import FIRST_LEG_M, cast_level
from sim_hal.world.robot import RAY_MASK
from tests.measure.wall_sides import random_views


def one_long_ray(world: World, angles: np.ndarray, far: float) -> np.ndarray:
    """The LiDAR's ranges as one ray of ``far`` each would give them (no legs)."""
    x, y, yaw = world.robot.x, world.robot.y, world.robot.yaw
    h = world.config.sim.lidar_height_m
    ends = [[x + far * math.cos(yaw + a), y + far * math.sin(yaw + a), h] for a in angles]
    hits = world.engine.p.rayTestBatch(
        [[x, y, h]] * len(angles),
        ends,
        collisionFilterMask=RAY_MASK,
        physicsClientId=world.engine.client,
    )
    out = np.array([hit[2] * far if hit[0] >= 0 else np.nan for hit in hits])
    out[(out < world.config.lidar.min_range_m) | (out > far)] = np.nan
    return out


def test_lidar_ranges_in_legs_match_one_long_ray() -> None:
    angles = np.linspace(-math.pi, math.pi, 360, endpoint=False)
    with World.from_map(BUNDLED_MAP, backend="tiny") as world:
        far = world.config.lidar.max_range_m
        poses = random_views(world, 6, 2) + random_views(world, 6, 3, 0.04)
        for pose in poses:
            world.set_robot_pose(*pose)
            legs, long = world.raycast(angles), one_long_ray(world, angles, far)
            assert np.array_equal(np.isnan(legs), np.isnan(long))
            assert np.nanmax(np.abs(legs - long)) < 1e-9
            assert np.isfinite(legs).sum() > 100  # the walls are in reach


def wall_room(wall_x: float) -> OccupancyMap:
    """A 10 x 4 m room with a wall across it whose west face lies at x = ``wall_x``."""
    res = 0.05
    grid = np.zeros((80, 200), dtype=np.int8)
    grid[:, round((wall_x + 5.0) / res)] = OCCUPIED
    return OccupancyMap(grid, res, (-5.0, -2.0, 0.0), "wall-room")


def test_a_face_on_a_legs_end_is_found() -> None:
    with World(wall_room(1.0), backend="tiny") as world:
        world.set_robot_pose(-3.0, 0.0, 0.0)
        face = -3.0 + float(one_long_ray(world, np.array([0.0]), 12.0)[0])  # float32 vertices
        for legs in (1, 2):  # the face exactly where the first leg ends, then the second
            x = face - legs * FIRST_LEG_M
            world.set_robot_pose(x, 0.0, 0.0)
            assert x + legs * FIRST_LEG_M == face
            assert abs(world.raycast([0.0])[0] - legs * FIRST_LEG_M) < 1e-9


def test_a_ray_goes_past_the_hits_it_is_told_to() -> None:
    with World(wall_room(1.0), backend="tiny") as world:
        world.set_robot_pose(-3.0, 0.0, 0.0)
        box = world.add_prop("box", -1.0, 0.0)
        origin = (-3.0, 0.0, 0.2)
        ahead = np.array([[1.0, 0.0]])
        seen: list[int] = []

        def past_the_box(points: np.ndarray, bodies: np.ndarray) -> np.ndarray:
            seen.extend(bodies.tolist())
            return bodies == box.id

        body, distance = cast_level(world.engine, origin, ahead, np.array([9.0]), mask=RAY_MASK)
        assert body[0] == box.id and abs(distance[0] - (2.0 - 0.25)) < 1e-6
        body, distance = cast_level(
            world.engine,
            origin,
            ahead,
            np.array([9.0]),
            mask=RAY_MASK,
            go_past=past_the_box,
            past_m=0.6,
        )
        walls = world.scene.ids("wall")[0]
        assert seen[0] == box.id and body[0] == walls and abs(distance[0] - 4.0) < 1e-6
