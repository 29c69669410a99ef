"""Wavefront OBJ text for the world's boxes and floor, with texture coordinates in metres.

PyBullet's own box shape stretches one copy of a texture over each face, so a
20 m wall would show one huge sheet of drywall. These meshes carry texture
coordinates of ``metres / tile``, which both renderers repeat, so walls and
floor keep a real-world texture scale. The same file serves as the static
triangle mesh for collisions and ray casts.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable, Sequence

import numpy as np

Box = tuple[float, float, float, float, float, float]  # x0, y0, z0, x1, y1, z1


class ObjWriter:
    """Accumulates quads (two triangles each) and renders them as OBJ text."""

    def __init__(self) -> None:
        self._v: list[str] = []
        self._vt: list[str] = []
        self._vn: list[str] = []
        self._f: list[str] = []
        self.quads = 0

    def quad(
        self,
        corners: Sequence[tuple[float, float, float]],
        uv: Sequence[tuple[float, float]],
        normal: tuple[float, float, float],
    ) -> None:
        """Add a planar quad; corners counter-clockwise seen from the ``normal`` side."""
        base = 4 * self.quads + 1
        n = self.quads + 1
        for x, y, z in corners:
            self._v.append(f"v {x:.4f} {y:.4f} {z:.4f}")
        for u, v in uv:
            self._vt.append(f"vt {u:.4f} {v:.4f}")
        self._vn.append(f"vn {normal[0]:.1f} {normal[1]:.1f} {normal[2]:.1f}")
        a, b, c, d = base, base + 1, base + 2, base + 3
        self._f.append(f"f {a}/{a}/{n} {b}/{b}/{n} {c}/{c}/{n}")
        self._f.append(f"f {a}/{a}/{n} {c}/{c}/{n} {d}/{d}/{n}")
        self.quads += 1

    def text(self) -> str:
        return (
            "\n".join(["# rover-fw sim world mesh", *self._v, *self._vt, *self._vn, *self._f])
            + "\n"
        )


def add_box(
    obj: ObjWriter,
    box: Box,
    tile_m: float,
    *,
    bottom: bool = False,
    sides: tuple[bool, bool, bool, bool] = (True, True, True, True),
) -> None:
    """The sides (-y, +x, +y, -x; those ``sides`` keeps) and the top of an axis-aligned
    box (the bottom only when asked)."""
    x0, y0, z0, x1, y1, z1 = box
    if x1 <= x0 or y1 <= y0 or z1 <= z0:
        raise ValueError(f"degenerate box {box}")
    h = (z1 - z0) / tile_m
    lx, ly = (x1 - x0) / tile_m, (y1 - y0) / tile_m
    u0x, u0y = x0 / tile_m, y0 / tile_m  # world-anchored, so neighbouring boxes line up
    side = [
        ([(x0, y0, z0), (x1, y0, z0), (x1, y0, z1), (x0, y0, z1)], u0x, lx, (0.0, -1.0, 0.0)),
        ([(x1, y0, z0), (x1, y1, z0), (x1, y1, z1), (x1, y0, z1)], u0y, ly, (1.0, 0.0, 0.0)),
        ([(x1, y1, z0), (x0, y1, z0), (x0, y1, z1), (x1, y1, z1)], -u0x - lx, lx, (0.0, 1.0, 0.0)),
        ([(x0, y1, z0), (x0, y0, z0), (x0, y0, z1), (x0, y1, z1)], -u0y - ly, ly, (-1.0, 0.0, 0.0)),
    ]
    v0 = z0 / tile_m
    for (corners, u, length, normal), keep in zip(side, sides, strict=True):
        if not keep:
            continue
        uv = [(u, v0), (u + length, v0), (u + length, v0 + h), (u, v0 + h)]
        obj.quad(corners, uv, normal)
    top = [(x0, y0, z1), (x1, y0, z1), (x1, y1, z1), (x0, y1, z1)]
    obj.quad(top, [(u0x, u0y), (u0x + lx, u0y), (u0x + lx, u0y + ly), (u0x, u0y + ly)], (0, 0, 1))
    if bottom:
        low = [(x0, y0, z0), (x0, y1, z0), (x1, y1, z0), (x1, y0, z0)]
        obj.quad(
            low, [(u0x, u0y), (u0x, u0y + ly), (u0x + lx, u0y + ly), (u0x + lx, u0y)], (0, 0, -1)
        )


def boxes_obj(
    boxes: Iterable[Box],
    tile_m: float,
    sides: Iterable[tuple[bool, bool, bool, bool]] | None = None,
) -> str:
    """One OBJ holding every box, each with the sides ``sides`` keeps (all by default)."""
    obj = ObjWriter()
    every = (True, True, True, True)
    kept = ((box, every) for box in boxes) if sides is None else zip(boxes, sides, strict=True)
    for box, keep in kept:
        add_box(obj, box, tile_m, sides=keep)
    if obj.quads == 0:
        raise ValueError("no boxes to mesh")
    return obj.text()


def floor_obj(x0: float, y0: float, x1: float, y1: float, *, tile_m: float, patch_m: float) -> str:
    """The floor as a grid of ``patch_m`` quads at z = 0 (small quads keep both
    renderers' texture interpolation and near-plane clipping well-behaved)."""
    obj = ObjWriter()
    xs = np.append(np.arange(x0, x1, patch_m), x1)
    ys = np.append(np.arange(y0, y1, patch_m), y1)
    for ya, yb in itertools.pairwise(ys):
        for xa, xb in itertools.pairwise(xs):
            if xb - xa < 1e-6 or yb - ya < 1e-6:
                continue
            corners = [(xa, ya, 0.0), (xb, ya, 0.0), (xb, yb, 0.0), (xa, yb, 0.0)]
            uv = [(xa / tile_m, ya / tile_m), (xb / tile_m, ya / tile_m)]
            uv += [(xb / tile_m, yb / tile_m), (xa / tile_m, yb / tile_m)]
            obj.quad(corners, uv, (0.0, 0.0, 1.0))
    return obj.text()
