"""Where the world's textures and models come from.

Textures are the small copies in ``sim_hal/assets/textures`` (licence in its
NOTICE.md); the teddy bear is read from the installed ``pybullet_data``
package at run time, never copied into the repository.
"""

from __future__ import annotations

from pathlib import Path

TEXTURES = Path(__file__).resolve().parents[1] / "assets" / "textures"

FLOOR_TEXTURE = TEXTURES / "floor_concrete_tiles.jpg"
WALL_TEXTURE = TEXTURES / "wall_drywall.jpg"
BOX_TEXTURE = TEXTURES / "box_cardboard.jpg"
SHELF_TEXTURE = TEXTURES / "shelf_wood.jpg"

#: Metres of floor or wall covered by one copy of a texture.
FLOOR_TILE_M = 2.0
WALL_TILE_M = 1.0

TEDDY_MESH = "teddy2_VHACD_CHs.obj"
#: Brown fur, linear RGBA.
TEDDY_RGBA = (0.45, 0.27, 0.12, 1.0)


def pybullet_data_file(name: str) -> Path:
    """A file of the ``pybullet_data`` package, with a clear error where it is missing."""
    import pybullet_data  # noqa: PLC0415 - the sim extra; maps load without it

    path = Path(pybullet_data.getDataPath()) / name
    if not path.is_file():
        raise FileNotFoundError(f"{name} not found in pybullet_data at {path.parent}")
    return path
