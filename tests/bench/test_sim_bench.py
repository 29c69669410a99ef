"""Timings of the sim world on this machine: renders per backend and size, steps, ray casts.

Run with ``make bench`` (``pytest tests/bench --benchmark-only --benchmark-enable``);
skipped in the normal test run. docs/sim.md quotes the numbers.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np
import pytest

from rover_fw.cli.bench_table import BUNDLED_MAP
from sim_hal.world import RenderBackendError, World

pytestmark = pytest.mark.bench

_worlds: dict[str, World] = {}


def warehouse(backend: str) -> World:
    """One bundled-warehouse world per backend, the bear 3 m ahead of the start."""
    if backend not in _worlds:
        try:
            world = World.from_map(BUNDLED_MAP, backend=backend)  # type: ignore[arg-type]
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
