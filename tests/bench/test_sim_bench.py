"""Timings of the sim world on this machine: renders per backend and size, steps, ray casts,
the oracle's render of the paper's scene with the walls culled and not, and a lockstep
oracle mission with the render in process, in the render worker, and in the worker with
the camera's latency.

Run with ``make bench`` (``pytest tests/bench --benchmark-only --benchmark-enable``);
skipped in the normal test run. docs/sim.md quotes the numbers.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from rover_fw.cli.bench_table import BUNDLED_MAP
from sim_hal.settings import SimSettings
from sim_hal.world import RenderBackendError, World
from tests.measure.wall_sides import random_views, render_all

pytestmark = pytest.mark.bench

_worlds: dict[str, World] = {}


def warehouse(backend: str) -> World:
    """One bundled-warehouse world per backend, the bear 3 m ahead of the start."""
    if backend not in _worlds:
        try:
            here = SimSettings(sim={"render_worker": False})  # the render itself, no pipe
            world = World.from_map(BUNDLED_MAP, here, backend=backend)  # type: ignore[arg-type]
        except RenderBackendError as exc:
            pytest.skip(f"{backend}: {exc}")
        start = world.places["start"]
        world.place_target((start.x, start.y + 3.0))
        world.render(64, 48)  # first render compiles shaders / allocates buffers
        _worlds[backend] = world
    return _worlds[backend]


@pytest.fixture(scope="module", autouse=True)
def _close_worlds() -> Iterator[None]:
    yield
    for world in _worlds.values():
        world.close()
    _worlds.clear()


@pytest.mark.parametrize("size", [(640, 480), (320, 240)], ids=["640x480", "320x240"])
@pytest.mark.parametrize("backend", ["egl", "tiny"])
def test_render(benchmark, backend: str, size: tuple[int, int]) -> None:
    world = warehouse(backend)
    world.render(*size)  # warm this size
    image = benchmark(world.render, *size)
    assert image.rgb.shape == (size[1], size[0], 3)


def test_step_without_rendering(benchmark) -> None:
    world = warehouse("tiny")
    start = world.places["start"]
    world.set_robot_pose(start.x, start.y, start.yaw or 0.0)

    def hundred_steps() -> None:
        for _ in range(100):
            world.step(0.01, vx=0.5, yaw_rate=0.3)

    benchmark(hundred_steps)
    assert world.time > 0


def test_step_sliding_along_a_wall(benchmark) -> None:
    world = warehouse("tiny")
    world.set_robot_pose(-6.5, -3.0, 0.0)

    def hundred_blocked_steps() -> None:
        for _ in range(100):
            world.step(0.01, vx=-1.0, vy=0.2)  # into the west wall, sliding north

    benchmark(hundred_blocked_steps)
    assert world.contact_count > 0


def test_raycast_360(benchmark) -> None:
    world = warehouse("tiny")
    angles = np.linspace(-math.pi, math.pi, 360, endpoint=False)
    ranges = benchmark(world.raycast, angles)
    assert np.isfinite(ranges).any()


def test_build_bundled_world(benchmark) -> None:
    def build() -> None:
        World.from_map(BUNDLED_MAP, backend="tiny").close()

    benchmark.pedantic(build, rounds=3, iterations=1)


PERC = Path(__file__).resolve().parents[2] / "../shared/data/maps/robosim2d_perc/world.yaml"


@pytest.mark.skipif(not PERC.exists(), reason="needs ../shared/data (the paper's scene)")
@pytest.mark.parametrize("chunk", [0.0, 0.5], ids=["every-wall", "culled"])
def test_oracle_render_of_the_paper_scene(benchmark, chunk: float) -> None:
    """The oracle's 160 x 120 render of 20 seeded views, walls culled or not (one group)."""
    sim = {"wall_chunk_m": chunk, "cull_min_wall_boxes": 0, "render_worker": False}
    with World.from_map(PERC, SimSettings(sim=sim), backend="tiny") as world:
        poses = random_views(world, 20, 0)
        render_all(world, poses[:1], (160, 120))  # the culler's chunks are made here
        benchmark.group = "oracle render, paper's scene, 20 views"
        images = benchmark.pedantic(render_all, (world, poses, (160, 120)), rounds=3)
    assert len(images) == 20 and all(img.seg.max() >= 0 for img in images)


MISSION_S = 20.0


@pytest.mark.parametrize(
    "sim",
    [
        {"render_worker": False, "camera_latency_s": 0.0},
        {"render_worker": True, "camera_latency_s": 0.0},
        {"render_worker": True, "camera_latency_s": 0.1},
    ],
    ids=["in-process", "worker", "worker-latency-0.1"],
)
def test_lockstep_oracle_mission(benchmark, tmp_path: Path, sim: dict) -> None:
    """20 simulated seconds of the bundled map's mission to ``north_bay`` (one group: the
    wall seconds of each; RTF = 20 / them)."""
    from tests.measure.oracle_rtf import lockstep_mission

    benchmark.group = f"lockstep oracle mission, bundled map, {MISSION_S:g} s simulated"
    runs = iter(range(100))
    simulated, _, _ = benchmark.pedantic(
        lambda: lockstep_mission(
            BUNDLED_MAP, "north_bay", MISSION_S, tmp_path / str(next(runs)), sim=sim
        ),
        rounds=2,
    )
    assert simulated == pytest.approx(MISSION_S, abs=0.1)
