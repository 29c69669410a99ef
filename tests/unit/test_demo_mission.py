"""`make demo` shows the paper's claim: the bear it finds is out of sight from the start."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest

from rover_fw.eval.grid import load_grid
from sim_hal.world import World

ROOT = Path(__file__).resolve().parents[2]


def _make_var(name: str) -> str:
    match = re.search(rf"^{name}\s*:=\s*(.+)$", (ROOT / "Makefile").read_text(), re.M)
    assert match, f"Makefile sets no {name}"
    return match.group(1).strip()


def _target_pixels_all_round(world: World, x: float, y: float) -> float:
    """Most of the camera's pixels showing the bear, turning on the spot in 15 deg steps."""
    most = 0.0
    for k in range(24):
        world.set_robot_pose(x, y, k * math.pi / 12)
        most = max(most, float(world.kind_mask(world.render(320, 240).seg, "target").mean()))
    return most


@pytest.mark.parametrize("place", ["DEMO", "target"])
def test_the_demo_bear_is_out_of_sight_from_the_start(place: str) -> None:
    """No pixel of the bear from the start in any heading; the old demo's bear is in sight."""
    map_yaml = ROOT / _make_var("DEMO_MAP")
    with World.from_map(map_yaml, backend="tiny") as world:
        start = world.places["start"]
        bear = world.place_target(_make_var("DEMO_TARGET_AT") if place == "DEMO" else place)
        seen = _target_pixels_all_round(world, start.x, start.y)
        geodesic = load_grid(map_yaml).geodesic_m((start.x, start.y), (bear.x, bear.y))
    assert (seen == 0.0) == (place == "DEMO")
    assert 5.0 < geodesic < 12.0
