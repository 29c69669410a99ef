"""Wall culling: the renders with hidden chunks equal the renders of every wall, value for value."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from rover_fw.cli.bench_table import BUNDLED_MAP
from sim_hal.settings import SimSettings
from sim_hal.world import OccupancyMap, World
from sim_hal.world.occupancy import OCCUPIED
from tests.measure.wall_sides import random_views, render_all
from tests.support.renders import assert_same_renders

PERC = Path(__file__).resolve().parents[2] / "../shared/data/maps/robosim2d_perc/world.yaml"
SIZE = (160, 120)


def settings(chunk_m: float) -> SimSettings:
    """Culling at ``chunk_m`` (0: off) on any map, however few its wall boxes, in this
    process (the tests read the culler; a render worker keeps its own)."""
    return SimSettings(
        sim={"wall_chunk_m": chunk_m, "cull_min_wall_boxes": 0, "render_worker": False}
    )


def compare_on(map_path: Path, poses: list[tuple[float, float, float]], chunk_m: float) -> World:
    """Render ``poses`` with and without culling; assert equal; the culled world, open."""
    with World.from_map(map_path, settings(0.0), backend="tiny") as whole:
        reference = render_all(whole, poses, SIZE)
    culled = World.from_map(map_path, settings(chunk_m), backend="tiny")
    assert_same_renders(render_all(culled, poses, SIZE), reference)
    return culled


def views(map_path: Path, count: int) -> list[tuple[float, float, float]]:
    """Half the views from free cells, half from beside walls (as a halted rover)."""
    with World.from_map(map_path, settings(0.0), backend="tiny") as world:
        return random_views(world, count // 2, 5) + random_views(world, count // 2, 6, 0.04)


def test_culled_renders_of_the_bundled_map_equal_whole_ones() -> None:
    world = compare_on(BUNDLED_MAP, views(BUNDLED_MAP, 16), 0.5)
    with world:
        assert world._culler is not None and not world._culler.shown.all()


@pytest.mark.skipif(not PERC.exists(), reason="needs ../shared/data (the paper's scene)")
def test_culled_renders_of_the_paper_scene_equal_whole_ones() -> None:
    # (-6.275, -1.025, -2.2928): pixel column 34 sees an 8.1 m wall past a corner 2.4 m
    # off that Bullet's widened triangle edge made the column's ray hit (the graze rule).
    poses = [(-6.275, -1.025, -2.292756278181666), *views(PERC, 24)]
    for chunk in (0.5, 2.0):
        compare_on(PERC, poses, chunk).close()


def corridor() -> OccupancyMap:
    """A 10 x 4 m room cut by two walls across it (x = 0 and x = 2) with a door in the first."""
    res = 0.05
    grid = np.zeros((80, 200), dtype=np.int8)
    grid[:, 100] = OCCUPIED
    grid[36:44, 100] = 0  # a 0.4 m door at y in [-0.2, 0.2]
    grid[:, 140] = OCCUPIED
    return OccupancyMap(grid, res, (-5.0, -2.0, 0.0), "corridor")


def chunks_beyond(world: World, x_min: float) -> np.ndarray:
    """Which chunks hold a wall cell east of ``x_min`` (world frame; the map is not turned)."""
    culler = world._culler
    assert culler is not None
    layout = culler.layout
    out = np.zeros(len(culler.bodies), dtype=bool)
    for iy, ix in np.argwhere(culler.cell_chunk >= 0):
        if layout.base[0] + ix * layout.resolution > x_min:
            out[culler.cell_chunk[iy, ix]] = True
    return out


def test_a_wall_behind_a_nearer_one_is_hidden_until_the_door_shows_it() -> None:
    with World(corridor(), settings(0.5), backend="tiny") as world:
        second = None
        for y, shows_second in ((1.5, False), (0.0, True)):  # the door out of view, then ahead
            world.set_robot_pose(-0.5, y, 0.0)
            world.render(*SIZE)
            culler = world._culler
            assert culler is not None
            if second is None:
                second = chunks_beyond(world, 1.9) & ~chunks_beyond(world, 2.2)
                behind = ~chunks_beyond(world, -4.9) | ~chunks_beyond(world, -0.6)
            assert second.any() and bool((second & culler.shown).any()) is shows_second
            assert not (behind & culler.shown).any()  # the west wall, behind the camera


def test_props_and_target_are_drawn_and_no_chunk_id_reaches_the_segmentation() -> None:
    with World(corridor(), settings(0.5), backend="tiny") as whole:
        whole.add_prop("box", -1.0, 0.0)
        whole.place_target((-0.6, 0.6))
        poses = [(-3.0, 0.0, 0.0), (-3.0, 1.0, -0.3), (-2.0, -1.5, 0.6)]
        culled_images = render_all(whole, poses, SIZE)
        registered = {-1, *whole.scene.bodies}
        assert {int(v) for img in culled_images for v in np.unique(img.seg)} <= registered
        kinds = whole.kind_image(culled_images[0].seg)
        assert kinds["box"].any() and kinds["target"].any() and kinds["wall"].any()
    with World(corridor(), settings(0.0), backend="tiny") as reference:
        reference.add_prop("box", -1.0, 0.0)
        reference.place_target((-0.6, 0.6))
        assert_same_renders(culled_images, render_all(reference, poses, SIZE))


def test_a_tilted_camera_draws_every_wall() -> None:
    tilted = {"geometry": {"camera_pitch_deg": 15.0}}
    poses = [(-1.5, 1.2, 0.0), (-3.0, 0.0, 0.3)]
    images = {}
    for chunk in (0.0, 0.5):
        sim = {"wall_chunk_m": chunk, "cull_min_wall_boxes": 0, "render_worker": False}
        config = SimSettings.model_validate({**tilted, "sim": sim})
        with World(corridor(), config, backend="tiny") as world:
            images[chunk] = render_all(world, poses, SIZE)
            if chunk:
                assert world._culler is not None and world._culler.shown.all()
    assert_same_renders(images[0.5], images[0.0])


def test_the_rays_copy_of_the_walls_changes_no_lidar_range_and_no_contact() -> None:
    angles = np.linspace(-math.pi, math.pi, 360, endpoint=False)
    runs = {}
    for chunk in (0.0, 0.5):
        with World(corridor(), settings(chunk), backend="tiny") as world:
            world.set_robot_pose(-1.5, 1.2, 0.0)
            world.render(*SIZE)
            ranges = world.raycast(angles)
            for _ in range(40):
                world.step(0.05, vx=1.0)
            runs[chunk] = (ranges, world.robot_pose(), world.contact_count)
    assert np.array_equal(runs[0.0][0], runs[0.5][0], equal_nan=True)
    assert runs[0.0][1] == runs[0.5][1] and runs[0.5][2] == runs[0.0][2] > 0


def test_chunk_size_zero_or_an_open_map_builds_no_culler() -> None:
    with World(corridor(), settings(0.0), backend="tiny") as world:
        world.render(*SIZE)
        assert world._culler is None
    in_process = SimSettings(sim={"render_worker": False})
    with World(corridor(), in_process, backend="tiny") as world:  # 7 wall boxes: under the default
        world.render(*SIZE)
        assert world._culler is None and world.config.sim.cull_min_wall_boxes > 7
