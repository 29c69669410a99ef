"""Render time with the wall sides no free cell can see left out, against every side drawn.

``python -m tests.measure.wall_sides [--map MAP] [--views N] [--rounds R] [--size WxH]``
builds the same world twice, once as the simulator does (the renderer's wall mesh
without the sides ``rectangles.open_sides`` finds closed) and once with every side of
every box (as before), renders the same ``N`` seeded views from reachable free cells in
each, the two worlds alternated round by round, and prints the best mean time per
render of each, their ratio, and how many pixels differ between the two (none
expected: the sides left out are inside the walls or face out of the map).
"""

from __future__ import annotations

import argparse
import contextlib
import math
import time
from collections.abc import Iterator
from unittest import mock

import numpy as np

from rover_fw.cli.bench_table import BUNDLED_MAP
from sim_hal.settings import SimSettings
from sim_hal.world.engine import CameraImage
from sim_hal.world.world import World


@contextlib.contextmanager
def every_side() -> Iterator[None]:
    """Worlds built inside draw every side of every wall box (the mesh before culling)."""
    with mock.patch("sim_hal.world.scene.open_sides", lambda rect, mask: (True,) * 4):
        yield


def random_views(
    world: World, count: int, seed: int, clearance_m: float = 0.1
) -> list[tuple[float, float, float]]:
    """``count`` seeded poses on free cells reachable from the start, ``clearance_m``
    clear of walls beyond the robot's radius."""
    rng = np.random.default_rng(seed)
    clearance = world.robot.radius + clearance_m
    x0, y0 = world.robot.x, world.robot.y
    poses = []
    for _ in range(count):
        x, y = world.free_space.random(rng, x0, y0, clearance)
        poses.append((x, y, float(rng.uniform(-math.pi, math.pi))))
    return poses


def render_all(
    world: World, poses: list[tuple[float, float, float]], size: tuple[int, int]
) -> list[CameraImage]:
    out = []
    for x, y, yaw in poses:
        world.set_robot_pose(x, y, yaw)
        out.append(world.render(*size))
    return out


def compare(
    worlds: dict[str, World],
    poses: list[tuple[float, float, float]],
    size: tuple[int, int],
    rounds: int,
) -> None:
    """Render ``poses`` in each world, alternating the order round by round; print the
    best mean time a render of each, their ratio to the first, and the values that differ
    from the first world's images."""
    best = dict.fromkeys(worlds, math.inf)
    images: dict[str, list[CameraImage]] = {}
    for k in range(rounds):
        order = list(worlds.items())
        for name, world in order if k % 2 == 0 else order[::-1]:
            began = time.perf_counter()
            images[name] = render_all(world, poses, size)
            best[name] = min(best[name], (time.perf_counter() - began) / len(poses))
    first = next(iter(worlds))
    print(f"  {len(poses)} views at {size[0]}x{size[1]}")
    for name, seconds in best.items():
        ratio = f", {seconds / best[first]:.2f}x {first}'s" if name != first else ""
        print(f"  {name}: {seconds * 1e3:.2f} ms a render (best of {rounds} rounds){ratio}")
    for name in list(worlds)[1:]:
        a, b = images[first], images[name]
        differ = {
            "rgb": sum(int((x.rgb != y.rgb).sum()) for x, y in zip(a, b, strict=True)),
            "depth": sum(int((x.depth != y.depth).sum()) for x, y in zip(a, b, strict=True)),
            "segmentation": sum(int((x.seg != y.seg).sum()) for x, y in zip(a, b, strict=True)),
        }
        print(
            f"  values of {name} that differ: " + ", ".join(f"{k} {v}" for k, v in differ.items())
        )


def size_arg(text: str) -> tuple[int, int]:
    width, height = (int(v) for v in text.split("x"))
    return width, height


def views_parser(doc: str) -> argparse.ArgumentParser:
    """The arguments every render comparison takes: map, views, rounds, size."""
    parser = argparse.ArgumentParser(description=doc.splitlines()[0])
    parser.add_argument("--map", default=str(BUNDLED_MAP))
    parser.add_argument("--views", type=int, default=40)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--size", type=size_arg, default=(160, 120))
    return parser


def main() -> None:
    args = views_parser(__doc__).parse_args()
    whole_walls = SimSettings(
        sim={"wall_chunk_m": 0.0, "render_worker": False}
    )  # sides alone, here
    with (
        World.from_map(args.map, whole_walls, backend="tiny") as culled,
        every_side(),
        World.from_map(args.map, whole_walls, backend="tiny") as whole,
    ):
        print(f"{args.map}: {culled.wall_boxes} wall boxes")
        compare(
            {"culled": culled, "every side": whole},
            random_views(culled, args.views, 0),
            args.size,
            args.rounds,
        )


if __name__ == "__main__":
    main()
