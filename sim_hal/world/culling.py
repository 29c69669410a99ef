"""Hide the wall chunks a view cannot see before TinyRenderer draws it.

TinyRenderer rasterizes every triangle it is given, so on a cluttered map most of
a render goes to walls standing behind nearer walls (docs/sim.md, "Wall culling").
Walls here are extruded map cells, floor to ``sim.wall_height_m``, and the camera
looks level from below their tops: a wall behind a nearer one in the plan is
behind it in the image too, in every pixel row. So one ray per pixel column,
cast in the plan against the walls alone, finds every wall the view can show;
the chunks those rays end in (and their neighbours, against rounding) are drawn,
the others are hidden for that render. Nothing else is culled: props, the floor
and the target are always drawn, and the rays pass through them.

The chunks are visual-only copies of the walls' rectangles grouped by
``sim.wall_chunk_m``; the walls' own body is hidden from the renderer and keeps its
collisions, and its filter group (``WALL_GROUP``) lets the rays hit walls alone.
Segment ids of the chunks are mapped back to the walls' body, so a culled render
equals the whole one value for value (tests and ``python -m tests.measure.wall_culling``
check that).
"""

from __future__ import annotations

import math

import numpy as np

from sim_hal.world import assets
from sim_hal.world.meshes import boxes_obj
from sim_hal.world.rays import cast_level
from sim_hal.world.scene import WALL_GROUP, Scene, WallLayout, wall_boxes

LEVEL_TOLERANCE = 1e-9  # |sin pitch| above this: a tilted view, drawn whole
GRAZE_M = 0.002  # a hit this close to a cell corner may be a widened edge: go on past it


class WallCuller:
    """Wall chunks shown or hidden per render; built on the GL thread (visual shapes)."""

    def __init__(self, scene: Scene, layout: WallLayout, chunk_m: float) -> None:
        if chunk_m <= 0:
            raise ValueError(f"chunk size must be positive, got {chunk_m}")
        self.scene = scene
        self.layout = layout
        p, cid = scene.p, scene.cid
        res = layout.resolution
        groups: dict[tuple[int, int], list[int]] = {}
        for i, r in enumerate(layout.rects):
            centre = ((r.ix0 + r.ix1) * res / 2, (r.iy0 + r.iy1) * res / 2)
            groups.setdefault((int(centre[0] // chunk_m), int(centre[1] // chunk_m)), []).append(i)
        self.cell_chunk = np.full(layout.blocked.shape, -1, dtype=np.int32)
        self.bodies: list[int] = []
        for members in groups.values():
            rects = [layout.rects[i] for i in members]
            boxes = wall_boxes(rects, res, layout.height)
            sides = [layout.sides[i] for i in members]
            obj = boxes_obj(boxes, assets.WALL_TILE_M, sides)
            for r in rects:
                self.cell_chunk[r.iy0 : r.iy1, r.ix0 : r.ix1] = len(self.bodies)
            self.bodies.append(scene.add_visual(obj, layout.base, layout.yaw))
        p.changeVisualShape(layout.body, -1, rgbaColor=(1, 1, 1, 0), physicsClientId=cid)
        self.shown = np.ones(len(self.bodies), dtype=bool)
        top = max([*self.bodies, layout.body])
        self._seg = np.arange(-1, top + 1, dtype=np.int32)  # segment id + 1 -> id drawn as
        self._seg[np.asarray(self.bodies, dtype=np.int64) + 1] = layout.body
        self._corners = outer_corners(layout.blocked)
        h, w = layout.blocked.shape
        corners = np.array([[0.0, 0.0], [w * res, 0.0], [w * res, h * res], [0.0, h * res]])
        world = corners @ self._rotation().T + np.asarray(layout.base[:2])
        self._box = (world.min(axis=0), world.max(axis=0))

    def _rotation(self) -> np.ndarray:
        c, s = math.cos(self.layout.yaw), math.sin(self.layout.yaw)
        return np.array([[c, -s], [s, c]])

    def applies(self, eye: tuple[float, float, float], look: tuple[float, float, float]) -> bool:
        """Whether the plan's rays decide this view: level, and from below the walls' tops."""
        dx, dy, dz = (look[i] - eye[i] for i in range(3))
        norm = math.sqrt(dx * dx + dy * dy + dz * dz)
        return norm > 0 and abs(dz) <= LEVEL_TOLERANCE * norm and 0 < eye[2] < self.layout.height

    def visible(
        self, eye: tuple[float, float, float], yaw: float, hfov_rad: float, width: int
    ) -> np.ndarray:
        """Which chunks a level view from ``eye`` along ``yaw`` can show (one bool each).

        A ray at every pixel column's direction, and one past each edge, to where it
        leaves the map, marks the chunks of the cell it ends in and of that cell's
        neighbours. Bullet widens a triangle's edges a little for ray tests (about 1e-4
        of its size): a hit within GRAZE_M of an outer corner may be the ray passing a
        wall's edge that the renderer sees past, so the ray goes on from beyond it.
        """
        ndc = (2.0 * np.arange(-1, width + 2) - width) / width
        angles = yaw + np.arctan(ndc * math.tan(hfov_rad / 2))
        d = np.stack([np.cos(angles), np.sin(angles)], axis=1)
        origin = np.asarray(eye[:2])
        lo, hi = self._box
        with np.errstate(divide="ignore"):
            exits = np.where(d > 0, (hi - origin) / d, np.where(d < 0, (lo - origin) / d, np.inf))
        reach = np.maximum(exits.min(axis=1), 0.0) + self.layout.resolution
        ends: list[np.ndarray] = []

        def past_corners(points: np.ndarray, _bodies: np.ndarray) -> np.ndarray:
            ends.append(points)  # every hit marks its chunks, a grazed corner's too
            return self._near_corner(points)

        engine = self.scene.engine
        cast_level(engine, eye, d, reach, mask=WALL_GROUP, go_past=past_corners, past_m=GRAZE_M)
        return self._chunks_at(np.concatenate(ends)) if ends else np.zeros(len(self.bodies), bool)

    def _local(self, points: np.ndarray) -> np.ndarray:
        """World (x, y) -> the wall grid's frame, in cells."""
        return (
            (points - np.asarray(self.layout.base[:2])) @ self._rotation() / self.layout.resolution
        )

    def _near_corner(self, points: np.ndarray) -> np.ndarray:
        """Whether each point lies within GRAZE_M of a wall corner a ray can pass."""
        cells = self._local(points)
        nearest = np.round(cells).astype(np.int64)
        gap = np.hypot(*(cells - nearest).T) * self.layout.resolution
        h, w = self._corners.shape
        ix, iy = np.clip(nearest[:, 0], 0, w - 1), np.clip(nearest[:, 1], 0, h - 1)
        return (gap < GRAZE_M) & self._corners[iy, ix]

    def _chunks_at(self, points: np.ndarray) -> np.ndarray:
        """The chunks of the cells around each ray's end (a hit lies on a cell's face)."""
        cells = np.floor(self._local(points)).astype(np.int64)
        h, w = self.cell_chunk.shape
        out = np.zeros(len(self.bodies), dtype=bool)
        for oy in (-1, 0, 1):
            for ox in (-1, 0, 1):
                k = self.cell_chunk[
                    np.clip(cells[:, 1] + oy, 0, h - 1), np.clip(cells[:, 0] + ox, 0, w - 1)
                ]
                out[k[k >= 0]] = True
        return out

    def show(self, wanted: np.ndarray) -> None:
        """Show exactly the ``wanted`` chunks (only the changed ones are touched); GL thread."""
        p = self.scene.p
        for k in np.flatnonzero(wanted != self.shown):
            alpha = 1.0 if wanted[k] else 0.0
            p.changeVisualShape(
                self.bodies[k], -1, rgbaColor=(1, 1, 1, alpha), physicsClientId=self.scene.cid
            )
        self.shown = wanted.copy()

    def show_all(self) -> None:
        self.show(np.ones(len(self.bodies), dtype=bool))

    def segment_ids(self, seg: np.ndarray) -> np.ndarray:
        """``seg`` with every chunk's id replaced by the walls' body id."""
        known = (seg >= -1) & (seg < len(self._seg) - 1)
        return np.where(known, self._seg[np.where(known, seg + 1, 0)], seg).astype(np.int32)


def outer_corners(blocked: np.ndarray) -> np.ndarray:
    """(H + 1) x (W + 1): grid points where a ray can pass a wall's edge, those with one
    wall cell of the four around them, or two across a diagonal."""
    padded = np.pad(blocked.astype(np.int8), 1)
    a, b = padded[:-1, :-1], padded[:-1, 1:]
    c, d = padded[1:, :-1], padded[1:, 1:]
    count = a + b + c + d
    return (count == 1) | ((count == 2) & (a == d))
