"""Render time with the wall chunks a view cannot see hidden, against every wall drawn.

``python -m tests.measure.wall_culling [--map MAP] [--views N] [--rounds R] [--size WxH]
[--chunk M ...]`` builds the map once with the walls culled (``sim.wall_chunk_m``, or
each ``--chunk`` given, on any map whatever ``sim.cull_min_wall_boxes`` says) and once
with ``sim.wall_chunk_m`` 0, renders the same ``N`` seeded views in each (half from
free cells 0.1 m clear of walls, half from cells 0.04 m clear, as a rover beside a
wall), the worlds alternated round by round, and
prints the best mean time a render of each, the ratio, and how many values differ
from the whole walls' images (none expected: sim_hal/world/culling.py).
"""

from __future__ import annotations

import contextlib

from sim_hal.settings import SimSettings
from sim_hal.world.world import World
from tests.measure.wall_sides import compare, random_views, views_parser


def main() -> None:
    parser = views_parser(__doc__)
    parser.add_argument("--chunk", type=float, nargs="*", default=[SimSettings().sim.wall_chunk_m])
    args = parser.parse_args()
    with contextlib.ExitStack() as stack:
        worlds = {
            "every wall": World.from_map(
                args.map,
                SimSettings(sim={"wall_chunk_m": 0.0, "render_worker": False}),
                backend="tiny",
            )
        }
        for chunk in args.chunk:
            config = SimSettings(
                sim={"wall_chunk_m": chunk, "cull_min_wall_boxes": 0, "render_worker": False}
            )
            worlds[f"{chunk:g} m chunks"] = World.from_map(args.map, config, backend="tiny")
        for world in worlds.values():
            stack.enter_context(world)
        first = worlds["every wall"]
        half = args.views // 2
        poses = random_views(first, half, 0) + random_views(first, args.views - half, 1, 0.04)
        print(f"{args.map}: {first.wall_boxes} wall boxes")
        compare(worlds, poses, args.size, args.rounds)


if __name__ == "__main__":
    main()
