"""The sim world: walls stop the robot, contacts are recorded, rays and renders see the scene."""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from hal.kinematics import Drive, Kinematics
from rover_fw.cli.bench_table import BUNDLED_MAP
from rover_fw.config import RoverConfig, load_config_text
from sim_hal.world import OccupancyMap, World
from sim_hal.world.occupancy import OCCUPIED
from tests.measure.wall_sides import every_side, random_views, render_all

RADIUS = RoverConfig().geometry.robot_radius_m


def room(width: float = 6.0, height: float = 4.0, wall_at_x: float | None = None) -> OccupancyMap:
    """Free room centred on the origin (the world adds the outer wall); optionally a
    one-cell (5 cm) wall across it at ``wall_at_x``."""
    res = 0.05
    grid = np.zeros((round(height / res), round(width / res)), dtype=np.int8)
    if wall_at_x is not None:
        grid[:, round((wall_at_x + width / 2) / res)] = OCCUPIED
    return OccupancyMap(grid, res, (-width / 2, -height / 2, 0.0), "room")


@pytest.fixture
def walled() -> Iterator[World]:
    with World(room(wall_at_x=1.0), backend="tiny") as world:
        world.set_robot_pose(-1.0, 0.0, 0.0)
        yield world


def test_robot_stops_at_a_wall_and_records_the_contact(walled: World) -> None:
    for _ in range(60):
        walled.step(0.05, vx=2.0)
    pose = walled.robot_pose()
    assert pose.x <= 1.0 - RADIUS + 1e-3  # the wall cell spans x in [1.0, 1.05]
    assert pose.x > 1.0 - RADIUS - 0.1  # it got there
    assert walled.contact_count >= 1
    first = walled.contacts[0]
    assert first.kind == "wall" and 0.0 < first.t <= 3.0
    assert first.x == pytest.approx(pose.x, abs=0.1) and first.normal[0] < -0.9
    assert pose.distance == pytest.approx(pose.x + 1.0, abs=1e-6)


def test_no_tunnelling_through_a_thin_wall_at_any_speed(walled: World) -> None:
    walled.step(0.1, vx=40.0)  # 4 m in one step across a 5 cm wall
    assert walled.robot_pose().x < 1.0 - RADIUS + 1e-3


def test_robot_slides_along_a_wall(walled: World) -> None:
    walled.set_robot_pose(1.0 - RADIUS - 0.01, 0.0, 0.0)
    for _ in range(20):
        walled.step(0.05, vx=1.0, vy=1.0)  # 45 deg into the wall
    pose = walled.robot_pose()
    assert pose.x < 1.0 - RADIUS + 1e-3
    assert pose.y > 0.8  # the lateral part carried on
    assert walled.contacts


def test_teleport_into_a_wall_is_refused(walled: World) -> None:
    with pytest.raises(ValueError, match="overlaps wall"):
        walled.set_robot_pose(1.0, 0.0, 0.0)
    assert walled.robot_pose().x == -1.0


def test_bad_step_input_is_rejected(walled: World) -> None:
    with pytest.raises(ValueError, match="dt"):
        walled.step(0.0, vx=1.0)
    with pytest.raises(ValueError, match="vx"):
        walled.step(0.1, vx=math.nan)
    with pytest.raises(ValueError, match="four finite"):
        walled.step_wheels(0.1, [1.0, 2.0, 3.0])


def test_contact_log_is_capped_but_counted() -> None:
    config = load_config_text("sim:\n  max_contacts: 3\n")
    with World(room(wall_at_x=1.0), config, backend="tiny") as world:
        world.set_robot_pose(1.0 - RADIUS - 0.005, 0.0, 0.0)
        for _ in range(10):
            world.step(0.05, vx=1.0)
        assert len(world.contacts) == 3
        assert world.contact_count == 10
        times = [c.t for c in world.contacts]
        assert times == sorted(times) and times[-1] == pytest.approx(0.5)


def test_turning_integrates_heading_and_reports_rates() -> None:
    with World(room(), backend="tiny") as world:
        world.set_robot_pose(0.0, 0.0, 0.0)
        for _ in range(100):
            world.step(0.01, yaw_rate=math.pi / 2)
        yaw, rate, accel, gyro = world.heading_sample()
        assert yaw == pytest.approx(math.pi / 2, abs=1e-9)
        assert rate == gyro[2] == pytest.approx(math.pi / 2)
        assert accel[2] == pytest.approx(9.80665)
        att = world.attitude()
        assert att.yaw == pytest.approx(math.pi / 2) and att.stamp == pytest.approx(1.0)
        # now accelerate forward (along +y in the world): body-frame accel is +x
        world.step(0.1, vx=0.5)
        _, _, accel, _ = world.heading_sample()
        assert accel[0] == pytest.approx(5.0, rel=1e-6) and abs(accel[1]) < 1e-6
        pose = world.robot_pose()
        assert pose.y == pytest.approx(0.05) and pose.vx == pytest.approx(0.5)


def test_wheel_speeds_move_the_robot_through_the_drive_kinematics() -> None:
    config = RoverConfig()
    with World(room(), config, backend="tiny") as world:
        world.set_robot_pose(0.0, 0.0, 0.0)
        kin = Kinematics.from_geometry(config.geometry)
        for _ in range(10):
            world.step_wheels(0.1, kin.to_wheels(0.0, 0.5, 0.0))  # omni: pure strafe left
        pose = world.robot_pose()
        assert pose.x == pytest.approx(0.0, abs=1e-9) and pose.y == pytest.approx(0.5)
        rpm = Drive(config.geometry).rim_to_motor_rpm(kin.to_wheels(0.4, 0.0, 0.0))
        world.step_motor_rpm(1.0, rpm)
        assert world.robot_pose().x == pytest.approx(0.4)


def test_differential_base_cannot_strafe() -> None:
    config = load_config_text("geometry:\n  drive: differential\n")
    with World(room(), config, backend="tiny") as world:
        world.set_robot_pose(0.0, 0.0, 0.0)
        world.step_wheels(0.5, [0.4, -0.4, -0.4, 0.4])  # what an omni strafe would send
        assert world.robot_pose().y == pytest.approx(0.0, abs=1e-9)


def test_raycast_measures_the_room_and_ignores_the_robot() -> None:
    with World(room(), backend="tiny") as world:
        world.set_robot_pose(0.0, 0.0, 0.0)
        angles = np.array([0.0, math.pi / 2, math.pi, -math.pi / 2, math.atan2(2, 3)])
        ranges = world.raycast(angles)
        expected = [3.0, 2.0, 3.0, 2.0, math.hypot(3, 2)]
        assert ranges == pytest.approx(expected, abs=0.01)
        world.set_robot_pose(0.0, 0.0, math.pi / 2)  # the LiDAR turns with the robot
        assert world.raycast([0.0])[0] == pytest.approx(2.0, abs=0.01)
        assert np.isnan(world.raycast([0.0], max_range=1.5)[0])
        assert world.raycast(np.zeros((2, 3))).shape == (2, 3)


def test_lidar_mount_yaw_turns_the_scan() -> None:
    config = load_config_text("lidar:\n  mount_yaw_deg: 90\n")
    with World(room(), config, backend="tiny") as world:
        world.set_robot_pose(0.0, 0.0, 0.0)
        assert world.raycast([0.0])[0] == pytest.approx(2.0, abs=0.01)


def test_props_block_rays_and_motion() -> None:
    with World(room(), backend="tiny") as world:
        world.set_robot_pose(-1.0, 0.0, 0.0)
        box = world.add_prop("box", 1.0, 0.0, size=(0.5, 0.4, 0.4))
        assert world.raycast([0.0])[0] == pytest.approx(1.75, abs=0.01)
        for _ in range(40):
            world.step(0.05, vx=1.0)
        assert world.robot_pose().x <= 0.75 - RADIUS + 1e-3
        assert world.contacts[-1].kind == "box" and world.contacts[-1].name == box.name
        shelf = world.add_prop("shelf", -1.0, 1.5, yaw=0.0)
        assert shelf.kind == "shelf"
        with pytest.raises(ValueError, match="unknown prop kind"):
            world.add_prop("sofa", 2.0, 1.0)
        with pytest.raises(ValueError, match="stand on the robot"):
            world.add_prop("box", world.robot_pose().x, 0.0)


def test_target_placement_by_name_and_coordinates() -> None:
    with World.from_map(BUNDLED_MAP, backend="tiny") as world:
        start = world.places["start"]
        pose = world.robot_pose()
        assert (pose.x, pose.y, pose.yaw) == pytest.approx((start.x, start.y, start.yaw))
        bear = world.place_target("target")
        assert (bear.x, bear.y) == pytest.approx(
            (world.places["target"].x, world.places["target"].y)
        )
        assert world.target_range() == pytest.approx(math.hypot(bear.x - start.x, bear.y - start.y))
        moved = world.place_target((1.0, 0.0))
        targets = [b for b in world.scene.bodies.values() if b.kind == "target"]
        assert targets == [moved] and world.target is moved  # one target only
        far = world.resolve("farthest")
        assert math.hypot(far.x - start.x, far.y - start.y) > 8.0
        with pytest.raises(KeyError, match="known: aisle"):
            world.place_target("kitchen")
        with pytest.raises(ValueError, match="clear of walls"):
            world.place_target((-7.0, 0.0))


def test_same_seed_same_world_other_seed_other_world() -> None:
    def build(seed: int) -> list[tuple[float, float]]:
        config = load_config_text(f"sim:\n  seed: {seed}\n")
        with World(room(8.0, 8.0), config, backend="tiny") as world:
            world.set_robot_pose(0.0, 0.0, 0.0)
            world.place_target("random")
            props = world.scatter_props(6, around=(0.0, 0.0), radius=3.0)
            assert len(props) == 6
            for _ in range(50):
                world.step(0.05, vx=0.8, yaw_rate=0.4)
            pose = world.robot_pose()
            spots = [(world.target.x, world.target.y)] if world.target else []
            return spots + [(b.x, b.y) for b in props] + [(pose.x, pose.y)]

    assert build(3) == build(3)
    assert build(3) != build(4)


def test_clutter_keeps_clear_of_robot_and_target() -> None:
    with World(room(8.0, 8.0), backend="tiny") as world:
        world.set_robot_pose(0.0, 0.0, 0.0)
        world.place_target((2.0, 0.0))
        for body in world.scatter_props(10, around=(1.0, 0.0), radius=3.0):
            assert math.hypot(body.x, body.y) > RADIUS + body.radius
            assert math.hypot(body.x - 2.0, body.y) > body.radius


def test_every_shared_map_builds_a_world(shared_maps: list[Path]) -> None:
    for path in shared_maps:
        with World.from_map(path, backend="tiny") as world:
            pose = world.robot_pose()
            assert world.free_space.clearance_at(pose.x, pose.y) > RADIUS, path
            assert 100 < world.wall_boxes < 5000, path
            ranges = world.raycast(np.linspace(-math.pi, math.pi, 36, endpoint=False))
            assert np.isfinite(ranges).sum() > 0, path


def test_render_shows_the_floor_below_and_the_bear_ahead() -> None:
    with World(room(8.0, 6.0), backend="tiny") as world:
        world.set_robot_pose(-2.0, 0.0, 0.0)
        world.place_target((0.0, 0.0))
        image = world.render(96, 72, 90.0)
        assert image.rgb.shape == (72, 96, 3) and image.rgb.dtype == np.uint8
        assert image.seg.shape == image.depth.shape == (72, 96)
        kinds = world.kind_image(image.seg)
        assert kinds["floor"][-1].all()  # the bottom row is floor
        bear = kinds["target"]
        assert bear.any() and not bear[:, :30].any() and not bear[:, -30:].any()
        eye_x = -2.0 + world.config.sim.camera_forward_m
        bear_depth = float(np.median(image.depth[bear]))
        assert bear_depth == pytest.approx(0.0 - eye_x, abs=0.25)
        colour = image.rgb[bear].mean(axis=0)
        assert colour[0] > colour[2] + 20  # brown: red well above blue
        wall = kinds["wall"]
        assert float(np.median(image.depth[wall])) > 4.0  # the far wall at x = 4


def test_a_wall_close_ahead_fills_the_view_even_when_touching_it() -> None:
    with World(room(wall_at_x=1.0), backend="tiny") as world:
        world.set_robot_pose(0.5, 0.0, 0.0)
        for _ in range(20):
            world.step(0.05, vx=1.0)
        assert world.robot_pose().x == pytest.approx(1.0 - RADIUS, abs=0.005)
        image = world.render(64, 48, 90.0)
        kinds = world.kind_image(image.seg)
        assert kinds["wall"][:36].mean() > 0.95  # no see-through at the near plane
        assert float(np.max(image.depth[kinds["wall"]])) < 1.0


@pytest.mark.timeout(60, method="thread")  # a regression hangs inside C: only a thread can tell
def test_axis_aligned_views_of_grid_walls_render() -> None:
    # TinyRenderer never returned for a view exactly along +y on this map (w = 0 vertices).
    with World.from_map(BUNDLED_MAP, backend="tiny") as world:
        start = world.places["start"]
        for yaw in (math.pi / 2, -math.pi / 2, 0.0, math.pi):
            world.set_robot_pose(start.x, start.y, yaw)
            assert world.render(32, 24).rgb.shape == (24, 32, 3)


def test_wall_sides_no_free_cell_can_see_are_left_out_of_the_render() -> None:
    """The same views with every side of every wall box drawn: the same pixels."""
    with World.from_map(BUNDLED_MAP, backend="tiny") as world:
        poses = random_views(world, 8, seed=3)
        culled = render_all(world, poses, (96, 72))
    with every_side(), World.from_map(BUNDLED_MAP, backend="tiny") as world:
        whole = render_all(world, poses, (96, 72))
    for a, b in zip(culled, whole, strict=True):
        assert np.array_equal(a.seg, b.seg)
        assert np.allclose(a.depth, b.depth, rtol=0, atol=1e-3)  # no wall face missing
        assert np.abs(a.rgb.astype(int) - b.rgb.astype(int)).mean() < 0.5


def test_kind_index_reads_segment_ids_as_kinds_and_follows_new_bodies() -> None:
    with World(room(), backend="tiny") as world:
        world.set_robot_pose(-1.0, 0.0, 0.0)
        ids = {kind: world.scene.ids(kind) for kind in ("floor", "wall", "box")}
        seg = np.array([[-1, ids["floor"][0], ids["wall"][0], 999, -7]])
        assert world.kind_mask(seg, "floor").tolist() == [[False, True, False, False, False]]
        assert world.kind_mask(seg, "wall").tolist() == [[False, False, True, False, False]]
        assert not ids["box"] and not world.kind_mask(seg, "box").any()
        box = world.add_prop("box", 1.0, 0.0)
        seg = np.array([box.id, ids["wall"][0]])
        assert world.kind_mask(seg, "box").tolist() == [True, False]
        assert world.kind_image(seg)["wall"].tolist() == [False, True]


THREADS = """
import threading
from sim_hal.world import World
world = World.open_floor(backend="{backend}")
world.set_robot_pose(-2.0, 0.0, 0.0)
out = {{}}
def other_thread():
    world.place_target((0.0, 0.0))
    world.add_prop("box", 0.0, 1.5)
    image = world.render(72, 40)  # a size never rendered before, off the building thread
    out["kinds"] = {{k: int(m.sum()) for k, m in world.kind_image(image.seg).items()}}
t = threading.Thread(target=other_thread)
t.start()
t.join()
world.close()
print(out["kinds"]["target"], out["kinds"]["box"])
"""


@pytest.mark.parametrize("backend", ["egl", "tiny"])
def test_bodies_and_renders_from_another_thread(backend: str) -> None:
    # In a child process: an EGL context used off its thread segfaults or draws nothing.
    import subprocess
    import sys

    code = THREADS.format(backend=backend)
    run = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False
    )
    if backend == "egl" and "EGL renderer unavailable" in run.stderr:
        pytest.skip("no EGL here")
    assert run.returncode == 0, run.stderr[-2000:]
    target, box = (int(v) for v in run.stdout.split()[-2:])
    assert target > 0 and box > 0


@pytest.mark.slow
def test_full_size_render_agrees_between_backends() -> None:
    """640x480 on both renderers: the same bodies in the same pixels, and sane depth."""
    from sim_hal.world import RenderBackendError

    seg = {}
    for backend in ("tiny", "egl"):
        try:
            world = World.from_map(BUNDLED_MAP, backend=backend)
        except RenderBackendError as exc:
            pytest.skip(str(exc))
        with world:
            start = world.places["start"]
            world.place_target((start.x, start.y + 3.0))
            image = world.render(640, 480)
            assert image.rgb.shape == (480, 640, 3) and image.rgb.std() > 10
            kinds = world.kind_image(image.seg)
            assert kinds["floor"].mean() > 0.3 and kinds["wall"].mean() > 0.1
            assert kinds["target"].sum() > 200
            assert float(np.median(image.depth[kinds["target"]])) == pytest.approx(2.8, abs=0.3)
            seg[backend] = np.select([kinds[k] for k in kinds], list(range(1, 6)), 0)
    assert (seg["tiny"] == seg["egl"]).mean() > 0.97
