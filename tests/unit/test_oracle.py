"""Oracle perception: scores from segmentation and depth, seeded errors, place descriptors."""

from __future__ import annotations

import logging
from collections.abc import Iterator

import numpy as np
import pytest

from rover_fw.config import RoverConfig, load_config_text
from rover_fw.middleware.familiarity import FamiliarityMiddleware, FamiliaritySettings
from sim_hal.camera import SimCamera
from sim_hal.clock import SimClock
from sim_hal.oracle import TARGET_UNSEEN, Oracle
from sim_hal.world import OccupancyMap, World
from sim_hal.world.occupancy import OCCUPIED

EXACT = """
sim:
  oracle:
    false_navigable_prob: 0.0
    missed_target_prob: 0.0
    score_noise_std: 0.0
"""


def hall(config: RoverConfig) -> World:
    """A 12 x 6 m hall with a one-cell wall across it at x = 3."""
    res = 0.05
    grid = np.zeros((120, 240), dtype=np.int8)
    grid[:, 180] = OCCUPIED
    return World(OccupancyMap(grid, res, (-6.0, -3.0, 0.0), "hall"), config, backend="tiny")


@pytest.fixture(scope="module")
def exact() -> Iterator[tuple[World, SimCamera, Oracle]]:
    config = load_config_text(EXACT)
    with hall(config) as world:
        camera = SimCamera(world, SimClock(), width=120, height=90)
        yield world, camera, Oracle(camera)


def test_bear_ahead_lights_the_centre_tiles(exact: tuple[World, SimCamera, Oracle]) -> None:
    world, camera, oracle = exact
    world.set_robot_pose(-3.0, 0.0, 0.0)
    world.place_target((-1.0, 0.0))
    frame = camera.read()
    assert frame is not None
    p = oracle.perceive(frame)
    assert p.source == "oracle" and p.stamp == frame.stamp and p.seq == frame.seq
    assert p.target.shape == p.navigability.shape == p.std.shape == (2, 3)
    assert (p.target[:, 1] > 0.3).all()  # centre column, both rows
    assert (p.target[:, [0, 2]] == TARGET_UNSEEN).all()
    assert (p.navigability[:, [0, 2]] > 0.5).all()  # open floor to the wall 6 m ahead
    assert np.all(p.familiarity == 0.0)  # no familiarity memory attached


def test_a_wall_close_ahead_is_not_navigable(exact: tuple[World, SimCamera, Oracle]) -> None:
    world, camera, oracle = exact
    world.place_target((-4.0, 2.0))  # out of view
    world.set_robot_pose(3.0 - 0.35, 0.0, 0.0)
    p = oracle.perceive(camera.capture())
    assert (p.navigability < -0.5).all()
    truth = oracle.truth(oracle.view_of(camera.capture()))
    assert (truth.wall_fraction > 0.9).all() and (truth.obstacle_depth < 0.6).all()
    world.set_robot_pose(3.0 - 1.8, 0.0, 0.0)  # 1.6 m from the lens: in between
    p = oracle.perceive(camera.capture())
    assert (np.abs(p.navigability) < 0.5).all()


def test_textureless_walls_fool_the_oracle_when_configured() -> None:
    config = load_config_text(
        EXACT.replace("false_navigable_prob: 0.0", "false_navigable_prob: 1.0")
        + "    textureless_std: 255.0\n"
    )
    with hall(config) as world:
        world.set_robot_pose(3.0 - 0.35, 0.0, 0.0)
        camera = SimCamera(world, SimClock(), width=96, height=72)
        oracle = Oracle(camera)
        p = oracle.perceive(camera.capture())
        assert (p.navigability > 0.25).all()
        assert oracle.stats["false_navigable_tiles"] == 6


def test_missed_targets_when_configured() -> None:
    config = load_config_text(EXACT.replace("missed_target_prob: 0.0", "missed_target_prob: 1.0"))
    with hall(config) as world:
        world.set_robot_pose(-3.0, 0.0, 0.0)
        world.place_target((-1.0, 0.0))
        camera = SimCamera(world, SimClock(), width=96, height=72)
        oracle = Oracle(camera)
        p = oracle.perceive(camera.capture())
        assert (p.target == TARGET_UNSEEN).all()
        assert oracle.stats["missed_target_frames"] == 1


def test_error_model_is_seeded() -> None:
    def scores(seed: int) -> np.ndarray:
        config = load_config_text(f"sim:\n  seed: {seed}\n")
        with hall(config) as world:
            world.set_robot_pose(-3.0, 0.0, 0.0)
            world.place_target((-1.0, 0.0))
            camera = SimCamera(world, SimClock(), width=64, height=48)
            oracle = Oracle(camera)
            out = []
            for _ in range(5):
                world.step(0.1, yaw_rate=0.5)
                p = oracle.perceive(camera.capture())
                out.append(np.concatenate([p.navigability.ravel(), p.target.ravel()]))
            return np.array(out)

    a, b = scores(7), scores(7)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, scores(8))


def test_descriptors_are_unit_and_encode_place_and_heading(
    exact: tuple[World, SimCamera, Oracle],
) -> None:
    world, camera, oracle = exact
    world.set_robot_pose(-3.0, 0.0, 0.0)

    def desc() -> np.ndarray:
        return oracle.descriptors(oracle.view_of(camera.capture()))

    here = desc()
    assert here.shape == (6, world.config.sim.oracle.descriptor_dim)
    assert np.allclose(np.linalg.norm(here, axis=1), 1.0, atol=1e-5)
    assert np.array_equal(here, desc())  # deterministic
    world.set_robot_pose(-2.9, 0.0, 0.0)
    assert (np.sum(here * desc(), axis=1) > 0.85).all()  # 10 cm on: the same places
    world.set_robot_pose(-3.0, 0.0, np.pi)
    assert (np.abs(here @ desc().T) < 0.35).all()  # turned round: other places


def test_familiarity_middleware_recognises_a_revisited_view(
    exact: tuple[World, SimCamera, Oracle],
) -> None:
    world, camera, oracle = exact
    # settle_s 0: every capture here is stamped at the same instant (the clock stands still)
    memory = FamiliarityMiddleware(
        world.config.sim.oracle.descriptor_dim, FamiliaritySettings(settle_s=0.0)
    )
    world.set_robot_pose(-3.0, 1.0, 0.5)
    first = oracle.perceive(camera.capture(), familiarity=memory)
    assert np.all(first.familiarity == 0.0)
    world.set_robot_pose(-4.0, -1.0, -2.5)
    oracle.perceive(camera.capture(), familiarity=memory)
    world.set_robot_pose(-3.0, 1.0, 0.5)
    again = oracle.perceive(camera.capture(), familiarity=memory)
    assert (again.familiarity > 0.5).all()
    emb = oracle.embedded(camera.capture())
    assert emb.embeddings.shape == (6, memory.dim) and emb.std.shape == (6,)


def test_every_log_line_says_oracle(caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.DEBUG, logger="sim_hal")
    with hall(load_config_text(EXACT)) as world:
        camera = SimCamera(world, SimClock(), width=48, height=36)
        oracle = Oracle(camera)
        old = camera.read()
        assert old is not None
        for _ in range(10):
            camera.capture()  # push the old frame's render out of the camera's memory
        p = oracle.perceive(old)
        assert p.source == "oracle" and oracle.stats["missing_views"] == 1
    records = [r for r in caplog.records if r.name.startswith("sim_hal.oracle")]
    assert len(records) >= 2
    assert all("oracle" in r.getMessage() for r in records)


def test_other_grids_follow_the_pipeline_config() -> None:
    config = load_config_text(EXACT + "pipeline:\n  grid_rows: 1\n  grid_cols: 4\n")
    with hall(config) as world:
        world.set_robot_pose(-3.0, 0.0, 0.0)
        camera = SimCamera(world, SimClock(), width=80, height=60)
        p = Oracle(camera).perceive(camera.capture())
        assert p.navigability.shape == p.target.shape == p.familiarity.shape == (1, 4)
