"""Oracle perception: scores from segmentation and depth, seeded errors, place descriptors."""

from __future__ import annotations

import logging
import math
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from rover_fw.config import RoverConfig, load_config_text
from rover_fw.middleware.familiarity import FamiliarityMiddleware, FamiliaritySettings
from sim_hal.camera import SimCamera
from sim_hal.clock import SimClock
from sim_hal.oracle import TARGET_UNSEEN, Oracle
from sim_hal.settings import OracleSettings
from sim_hal.world import OccupancyMap, World
from sim_hal.world.engine import CameraImage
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


def test_the_small_render_scores_like_the_full_one() -> None:
    """Oracle missions render at sim.oracle.render_width x render_height (160 x 120)."""
    truths = []
    size = OracleSettings()
    with hall(load_config_text(EXACT)) as world:
        world.set_robot_pose(-3.0, 0.5, 0.2)
        world.place_target((-1.2, 0.3))
        for width, height in ((640, 480), (size.render_width, size.render_height)):
            camera = SimCamera(world, SimClock(), width=width, height=height)
            oracle = Oracle(camera)
            truths.append(oracle.truth(oracle.view_of(camera.capture())))
    full, small = truths
    assert (full.target_fraction > 0).any()
    assert np.allclose(small.target_fraction, full.target_fraction, atol=0.005)
    assert np.allclose(small.navigability, full.navigability, atol=0.05)
    assert np.allclose(small.std, full.std, atol=3.0)


def test_a_blank_wall_is_misjudged_the_same_way_in_every_frame() -> None:
    """The error belongs to the patch of wall, not the frame (CLIP sees the same view alike)."""
    config = load_config_text(
        EXACT.replace("false_navigable_prob: 0.0", "false_navigable_prob: 0.5")
        + "    textureless_std: 255.0\n"
    )
    with hall(config) as world:
        camera = SimCamera(world, SimClock(), width=96, height=72)
        oracle = Oracle(camera)
        flips = set()
        for y in np.linspace(-2.0, 2.0, 9):  # along the wall: other patches, other draws
            world.set_robot_pose(3.0 - 0.35, float(y), 0.0)
            frames = [oracle.perceive(camera.capture()).navigability for _ in range(4)]
            assert all(np.array_equal(frames[0], f) for f in frames[1:])
            flips.add(tuple((frames[0] > 0).ravel()))
        assert len(flips) > 1  # some patches are misjudged, others not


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


def test_descriptors_are_unit_and_alike_only_for_views_of_the_same_place(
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
    world.set_robot_pose(-1.0, 0.0, 0.0)
    assert (np.abs(here[:3] @ desc()[:3].T) < 0.35).all()  # 2 m on: other floor


def test_a_view_of_nothing_has_zero_descriptors_that_are_never_memorised(
    exact: tuple[World, SimCamera, Oracle],
) -> None:
    world, camera, oracle = exact
    world.set_robot_pose(-3.0, 0.0, 0.0)
    seen = oracle.view_of(camera.capture())
    far = world.config.sim.far_clip_m
    blank = replace(
        seen,
        image=CameraImage(
            seen.image.rgb,
            np.full_like(seen.image.seg, -1),
            np.full_like(seen.image.depth, far),
        ),
    )
    assert not oracle.descriptors(blank).any()
    memory = FamiliarityMiddleware(world.config.sim.oracle.descriptor_dim)
    p = oracle.perceive(blank, familiarity=memory)
    assert np.all(p.familiarity == 0.0) and memory.size == 0


def test_familiarity_truth_labels_views_seen_a_gap_earlier(
    exact: tuple[World, SimCamera, Oracle],
) -> None:
    """East, then west, then east again 3.2 s on: only the second look east is on seen places."""
    world, camera, _ = exact
    oracle = Oracle(camera)
    memory = FamiliarityMiddleware(world.config.sim.oracle.descriptor_dim)
    t = 100.0
    for yaw, frames in ((0.0, 2), (np.pi, 30), (0.0, 2)):
        world.set_robot_pose(-3.0, 0.0, yaw)
        for _ in range(frames):
            t += 0.1
            oracle.perceive(camera.capture(t), familiarity=memory)
    truth = oracle.familiarity_truth()
    assert truth.tiles == 34 * 6 and truth.seen == 2 * 6  # 31 and 32 camera frames back
    assert truth.auc == 1.0 and truth.mean_seen > 0.9 and truth.mean_unseen < 0.05
    assert oracle.familiarity_truth().describe().startswith("204 tiles, 12 on seen places")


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


def look_out_and_back() -> Iterator[tuple[float, float, float]]:
    """Poses 0.1 s apart on the PERC hall: a full turn at point C, 2.1 m out, a full turn,
    back, a full turn (0.8 rad/s and 0.3 m/s, as the look-around and navigate drive)."""
    here, there = (-3.6, -2.1), (-5.47, -3.17)
    out = math.atan2(there[1] - here[1], there[0] - here[0])
    turn = [0.08 * k for k in range(79)]
    yield from ((*here, out + a) for a in turn)
    for a, b, yaw in ((here, there, out), (there, here, out + math.pi)):
        n = round(math.dist(a, b) / 0.03)
        yield from (
            (a[0] + (b[0] - a[0]) * k / n, a[1] + (b[1] - a[1]) * k / n, yaw) for k in range(n)
        )
        yield from ((*b, yaw + x) for x in turn)


@pytest.mark.slow
def test_familiarity_tells_seen_from_unseen_places_on_a_drive(shared_maps: list[Path]) -> None:
    """The real middleware on the oracle's descriptors against the seen views: AUC >= 0.8.

    Every third pose is rendered and perceived (about the 3.5 frames/s a mission's
    pipeline keeps), from a camera whose rate says so, so the truth's 3 s gap is 10 frames.
    """
    perc = [p for p in shared_maps if p.parent.name == "robosim2d_perc"]
    if not perc:
        pytest.skip("the PERC map is not among the shared maps")
    config = load_config_text("")
    with World.from_map(perc[0], config, backend="tiny") as world:
        camera = SimCamera(world, SimClock(), width=96, height=72, rate_hz=10 / 3)
        oracle = Oracle(camera)
        memory = FamiliarityMiddleware(
            config.sim.oracle.descriptor_dim, FamiliaritySettings.from_config(config.familiarity)
        )
        for i, (x, y, yaw) in enumerate(look_out_and_back()):
            if i % 3 == 0:
                world.set_robot_pose(x, y, yaw)
                oracle.perceive(camera.capture(0.1 * i), familiarity=memory)
        truth = oracle.familiarity_truth()
    assert 0.2 < truth.seen / truth.tiles < 0.8  # both kinds of tile, in numbers
    assert truth.auc >= 0.8, truth.describe()
    assert truth.mean_seen > 0.6 and truth.mean_unseen < 0.3
