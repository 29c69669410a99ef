"""Blank walls: a column plain in every tile reads as a wall, for every behaviour."""

from __future__ import annotations

import numpy as np
import pytest
from support import perception
from support.mission import MissionRig

from hal.perception import Perception
from rover_fw.config.schema import RoverConfig
from statemachine.blank_walls import blank_columns, distrust_blank_columns
from statemachine.settings import Ablation, BlankWalls


def frame(std: np.ndarray) -> Perception:
    return Perception(np.full((2, 3), 0.7), np.full((2, 3), -0.5), np.zeros((2, 3)), std, stamp=1.0)


def test_a_column_plain_from_the_floor_up_reads_as_a_wall() -> None:
    # left: plain floor near, the far scene above it; middle: a blank wall; right: textured
    std = np.array([[6.0, 6.0, 40.0], [45.0, 7.0, 50.0]])
    p = distrust_blank_columns(frame(std), 10.0)
    assert blank_columns(frame(std), 10.0).tolist() == [False, True, False]
    assert p.navigability[:, 1].tolist() == [-1.0, -1.0]
    assert np.all(p.navigability[:, [0, 2]] == 0.7)  # one plain tile is no wall
    assert np.array_equal(p.std, std) and np.array_equal(p.target, frame(std).target)


def test_off_or_nothing_blank_gives_the_frame_back() -> None:
    p = frame(np.full((2, 3), 5.0))
    assert distrust_blank_columns(p, None) is p
    textured = perception(1.0, nav=0.7, std=50.0)
    assert distrust_blank_columns(textured, 10.0) is textured


def blank_wall_ahead(rig: MissionRig) -> Perception:
    """Scored open ahead (CLIP's blank-wall error), plain from the floor up; posts beside."""
    return perception(rig.t, nav=[-0.9, 0.7, -0.9], std=[[40.0, 6.0, 40.0], [40.0, 7.0, 40.0]])


@pytest.mark.parametrize(("column_std", "drives_on"), [(None, True), (10.0, False)])
def test_navigate_does_not_drive_into_a_blank_wall(
    column_std: float | None, drives_on: bool
) -> None:
    config = RoverConfig(
        ablation=Ablation(look_around=False), blank_walls=BlankWalls(column_std=column_std)
    )
    rig = MissionRig(config, view=blank_wall_ahead)
    rig.mission.start()
    for _ in range(5):
        rig.tick()
    assert rig.state == "navigate"
    assert (rig.commands[-1].vx > 0.1) is drives_on
