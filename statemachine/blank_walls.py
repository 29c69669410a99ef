"""Blank walls: a column of the grid with nothing to see in any tile is read as a wall.

CLIP scores a texture-less surface close to the camera as open floor (paper,
Limitations: "blank walls or white floors"), and the paper's mitigation is the tile
pixel std. One feature-poor tile says little, since near floor is plain too. A
whole column of them does: an open view has the far scene in its far tile, and
only a surface that fills the view from the floor up leaves every tile of the
column plain. The behaviours then see that column's navigability as a wall's (-1),
so the mixer does not drive into it and the look-around does not rank it. Measured
on recordings of the paper's scene (docs/decision.md): of the frames whose middle
column was plain in both rows and scored navigable, 99 % had the LiDAR's forward
range under 1.2 m. Off by default (``blank_walls.column_std: null``): in whole missions it
did not pay on the depot (docs/decision.md).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from hal.perception import Perception

WALL = -1.0


def blank_columns(p: Perception, std_max: float) -> np.ndarray:
    """Per column: True where every tile's pixel std is below ``std_max``."""
    return np.all(p.std < std_max, axis=0)


def distrust_blank_columns(p: Perception, std_max: float | None) -> Perception:
    """``p`` with the navigability of its blank columns at a wall's; unchanged when None."""
    if std_max is None:
        return p
    blank = blank_columns(p, std_max)
    if not blank.any():
        return p
    return replace(p, navigability=np.where(blank[np.newaxis, :], WALL, p.navigability))
