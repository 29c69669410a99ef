"""Maps without named places get ``start`` and ``target``: the ends of their longest way."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from rover_fw.config import RoverConfig
from sim_hal.rig import place_start_and_target
from sim_hal.world import World

RES = 0.05


def l_corridor(folder: Path, places: str | None = None) -> Path:
    """A hand-made 4 x 4 m map: an L of corridors 1 m wide, west arm along y = 0.5..1.5
    from x = 0 to 4, north arm along x = 3..4 up to y = 4; the rest is wall."""
    free = np.zeros((80, 80), dtype=bool)  # rows: y / RES, 0 = lowest y
    free[10:30, 0:80] = True
    free[10:80, 60:80] = True
    pixels = np.where(free, 254, 0).astype(np.uint8)[::-1]  # image row 0 is the top
    Image.fromarray(pixels).save(folder / "l.pgm")
    (folder / "l.yaml").write_text(
        f"image: l.pgm\nresolution: {RES}\norigin: [0.0, 0.0, 0.0]\n"
        "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    if places is not None:
        (folder / "l.places.yaml").write_text(places)
    return folder / "l.yaml"


def test_a_map_without_places_starts_at_one_end_of_its_longest_way(tmp_path: Path) -> None:
    with World.from_map(l_corridor(tmp_path), backend="tiny") as world:
        start, target = world.resolve("start"), world.resolve("target")
        ends = sorted([(start.x, start.y), (target.x, target.y)])
        # the far ends of both arms, kept robot radius + margin from the walls
        margin = RoverConfig().geometry.robot_radius_m + 0.1
        assert ends[0][0] < 0.05 + margin + RES and 0.5 < ends[0][1] < 1.5
        assert 3.0 < ends[1][0] < 4.0 and ends[1][1] > 4.0 - margin - 2 * RES
        pose = world.robot_pose()
        assert (pose.x, pose.y) == (start.x, start.y)  # the world starts the robot there
        place_start_and_target(world, None, "target")  # what `rover-fw sim` does by default
        assert world.target is not None
        assert math.hypot(world.target.x - target.x, world.target.y - target.y) < 1e-9


def test_a_named_start_gets_the_farthest_target_by_path(tmp_path: Path) -> None:
    places = "places:\n  start: {x: 3.5, y: 3.5}\n"
    with World.from_map(l_corridor(tmp_path, places), backend="tiny") as world:
        assert (world.resolve("start").x, world.resolve("start").y) == (3.5, 3.5)
        target = world.resolve("target")
        assert target.x < 1.0 and 0.5 < target.y < 1.5  # the west end, not the nearer corner


def test_eval_on_a_map_without_places_uses_its_start_and_target(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    from rover_fw.cli import main

    out = tmp_path / "out"
    argv = ["eval", "--map", str(l_corridor(tmp_path)), "--methods", "bug2_left"]
    assert main([*argv, "--workers", "1", "--out", str(out)]) == 0
    assert "names fewer than two places; using start" in capsys.readouterr().err
    lines = (out / "results.jsonl").read_text().splitlines()
    pairs = {(json.loads(x)["spec"]["source"], json.loads(x)["spec"]["target"]) for x in lines}
    assert pairs == {("start", "target"), ("target", "start")}
