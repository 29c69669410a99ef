"""Static bodies of the world: floor and walls from the map, props, and the target.

Every body is registered with a *kind* (``floor``, ``wall``, ``box``, ``shelf``,
``target``) so the segmentation image can be read as classes by the oracle.
Meshes are written to a private temporary folder that lives as long as the scene.
"""

from __future__ import annotations

import math
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sim_hal.world import assets
from sim_hal.world.engine import Engine
from sim_hal.world.meshes import Box, boxes_obj, floor_obj
from sim_hal.world.occupancy import OccupancyMap
from sim_hal.world.rectangles import Rect, merge_rectangles, open_sides

KINDS = ("floor", "wall", "box", "shelf", "target")

#: Default prop sizes (length x, width y, height z) in metres.
PROP_SIZES: dict[str, tuple[float, float, float]] = {
    "box": (0.5, 0.4, 0.4),
    "shelf": (1.2, 0.45, 1.6),
}
TARGET_HEIGHT_M = 0.45
STATIC_GROUP = 2  # Bullet's collision filter group of static bodies (props, the target)
WALL_GROUP = 1 << 5  # the walls' own group, so that a ray test can ask for walls alone
WALL_MASK = 0xFFFF & ~(STATIC_GROUP | WALL_GROUP)  # what the walls collide with, as before


@dataclass(frozen=True)
class WallLayout:
    """The walls as :meth:`Scene.add_map` built them: what wall culling is made from."""

    body: int  # the walls' body (collisions, ray casts, segment id)
    rects: tuple[Rect, ...]
    sides: tuple[tuple[bool, bool, bool, bool], ...]  # the sides of each the renderer draws
    blocked: np.ndarray  # the padded wall grid the rectangles cover
    resolution: float
    base: tuple[float, float, float]  # world position of the grid's cell (0, 0) corner
    yaw: float
    height: float


@dataclass(frozen=True)
class Body:
    """One body in the scene and where it stands."""

    id: int
    kind: str
    name: str
    x: float
    y: float
    yaw: float
    radius: float  # footprint circumradius, for placement checks
    size: tuple[float, float, float] | None = None  # x, y, z extent of props (body frame)


class Scene:
    """Builds bodies into an :class:`Engine` and remembers what each one is."""

    def __init__(self, engine: Engine) -> None:
        self.engine = engine
        self.p = engine.p
        self.bodies: dict[int, Body] = {}
        self._tmp = tempfile.TemporaryDirectory(prefix="rover-fw-world-")
        self._textures: dict[Path, int] = {}
        self._meshes = 0
        self._lut: np.ndarray | None = None  # segment id + 1 -> kind index (kind_index)
        self.walls: WallLayout | None = None  # what add_map built (wall culling reads it)
        self.version = 0  # bumped by every body added or removed (the render worker's copy)

    @property
    def cid(self) -> int:
        return self.engine.client

    def close(self) -> None:
        self._tmp.cleanup()

    def kind_of(self, body_id: int) -> str | None:
        body = self.bodies.get(body_id)
        return body.kind if body else None

    def ids(self, *kinds: str) -> list[int]:
        return [b.id for b in self.bodies.values() if b.kind in kinds]

    def kind_index(self, seg: np.ndarray) -> np.ndarray:
        """Index into ``KINDS`` of the body behind each segment id (-1: none, or unknown).

        One table lookup per pixel: the oracle reads every frame's segmentation as
        classes, and a membership test per kind cost five passes over the image.
        """
        if self._lut is None:
            top = max(self.bodies, default=-1)
            self._lut = np.full(top + 2, -1, dtype=np.int8)  # [0] is id -1 (nothing)
            for body in self.bodies.values():
                self._lut[body.id + 1] = KINDS.index(body.kind)
        seg = np.asarray(seg)
        known = (seg >= -1) & (seg < len(self._lut) - 1)
        return np.where(known, self._lut[np.where(known, seg + 1, 0)], -1)

    def obstacles(self) -> list[int]:
        """Bodies the robot collides with (everything but the floor)."""
        return [b.id for b in self.bodies.values() if b.kind != "floor"]

    # -- building blocks ------------------------------------------------------

    def _texture(self, path: Path) -> int:
        if path not in self._textures:
            tex = self.p.loadTexture(str(path), physicsClientId=self.cid)
            if tex < 0:
                raise FileNotFoundError(f"cannot load texture {path}")
            self._textures[path] = tex
        return self._textures[path]

    def _write(self, text: str) -> str:
        self._meshes += 1
        path = Path(self._tmp.name) / f"mesh{self._meshes}.obj"
        path.write_text(text)
        return str(path)

    def _visual_mesh(self, obj_text: str) -> tuple[int, str]:
        path = self._write(obj_text)
        vis = self.p.createVisualShape(self.p.GEOM_MESH, fileName=path, physicsClientId=self.cid)
        return vis, path

    def _body(
        self,
        vis: int,
        col: int,
        position: tuple[float, float, float],
        yaw: float,
        texture: Path | None = None,
    ) -> int:
        p = self.p
        body = p.createMultiBody(
            baseMass=0,
            baseCollisionShapeIndex=col,
            baseVisualShapeIndex=vis,
            basePosition=position,
            baseOrientation=p.getQuaternionFromEuler((0.0, 0.0, yaw)),
            physicsClientId=self.cid,
        )
        self.version += 1
        if texture is not None:
            p.changeVisualShape(
                body, -1, textureUniqueId=self._texture(texture), physicsClientId=self.cid
            )
        return body

    def add_visual(self, obj_text: str, position: tuple[float, float, float], yaw: float) -> int:
        """A static body with a wall-textured mesh and no collision shape (drawn only)."""
        vis, _ = self._visual_mesh(obj_text)
        return self._body(vis, -1, position, yaw, assets.WALL_TEXTURE)

    def _register(self, body: Body) -> Body:
        self.bodies[body.id] = body
        self._lut = None
        return body

    # -- the map ----------------------------------------------------------------

    def add_map(
        self, occupancy: OccupancyMap, blocked: np.ndarray, wall_height: float
    ) -> list[Rect]:
        """Floor under the whole map and walls over ``blocked`` (already padded by one
        cell of wall on every side, so the map's edge is a wall)."""
        res = occupancy.resolution
        rects = merge_rectangles(blocked)
        ox, oy, yaw = occupancy.origin
        # The padded grid starts one cell before the map's lower-left corner.
        c, s = math.cos(yaw), math.sin(yaw)
        base = (ox - res * c + res * s, oy - res * s - res * c, 0.0)
        boxes = wall_boxes(rects, res, wall_height)
        if boxes:
            # The renderer gets only the sides a free cell can see (a sixth fewer quads
            # on the paper's scene, the same pixels); collisions and ray casts keep
            # every box whole, so contacts and the LiDAR stay as they were.
            seen = [open_sides(r, blocked) for r in rects]
            vis, _ = self._visual_mesh(boxes_obj(boxes, assets.WALL_TILE_M, seen))
            col = self.p.createCollisionShape(
                self.p.GEOM_MESH,
                fileName=self._write(boxes_obj(boxes, assets.WALL_TILE_M)),
                flags=self.p.GEOM_FORCE_CONCAVE_TRIMESH,
                physicsClientId=self.cid,
            )
            walls = self._body(vis, col, base, yaw, assets.WALL_TEXTURE)
            self.p.setCollisionFilterGroupMask(
                walls, -1, WALL_GROUP, WALL_MASK, physicsClientId=self.cid
            )
            self._register(Body(walls, "wall", "walls", base[0], base[1], yaw, 0.0))
            self.walls = WallLayout(
                walls, tuple(rects), tuple(seen), blocked, res, base, yaw, wall_height
            )
        h, w = blocked.shape
        vis, _ = self._visual_mesh(
            floor_obj(0.0, 0.0, w * res, h * res, tile_m=assets.FLOOR_TILE_M, patch_m=2.0)
        )
        floor = self._body(vis, -1, base, yaw, assets.FLOOR_TEXTURE)
        self._register(Body(floor, "floor", "floor", base[0], base[1], yaw, 0.0))
        return rects

    # -- props and the target -----------------------------------------------------

    def add_prop(
        self,
        kind: str,
        x: float,
        y: float,
        yaw: float = 0.0,
        *,
        size: tuple[float, float, float] | None = None,
        name: str | None = None,
    ) -> Body:
        """A cardboard box or a wooden shelf unit standing on the floor at ``(x, y)``."""
        if kind not in PROP_SIZES:
            raise ValueError(f"unknown prop kind {kind!r}; kinds are {', '.join(PROP_SIZES)}")
        lx, ly, lz = size or PROP_SIZES[kind]
        if min(lx, ly, lz) <= 0:
            raise ValueError(f"prop size must be positive, got {(lx, ly, lz)}")
        p = self.p
        if kind == "box":
            parts: list[Box] = [(-lx / 2, -ly / 2, 0.0, lx / 2, ly / 2, lz)]
            texture, tile = assets.BOX_TEXTURE, max(lx, ly, lz)
        else:
            parts = _shelf_parts(lx, ly, lz)
            texture, tile = assets.SHELF_TEXTURE, 1.0
        vis, _ = self._visual_mesh(boxes_obj(parts, tile))
        # Collision: the solid footprint, so nothing drives under a shelf's bottom board.
        col = p.createCollisionShape(
            p.GEOM_BOX,
            halfExtents=(lx / 2, ly / 2, lz / 2),
            collisionFramePosition=(0.0, 0.0, lz / 2),
            physicsClientId=self.cid,
        )
        body = self._body(vis, col, (x, y, 0.0), yaw, texture)
        radius = math.hypot(lx, ly) / 2
        label = name or f"{kind}{len(self.bodies)}"
        return self._register(Body(body, kind, label, x, y, yaw, radius, (lx, ly, lz)))

    def add_target(self, x: float, y: float, yaw: float = 0.0, name: str = "teddy") -> Body:
        """The pybullet_data teddy bear, tinted brown, sitting on the floor facing ``yaw``."""
        p = self.p
        mesh = assets.pybullet_data_file(assets.TEDDY_MESH)
        lo, hi = _obj_bounds(mesh)
        scale = TARGET_HEIGHT_M / float(hi[1] - lo[1])  # the mesh is modelled y-up
        # y-up -> z-up: roll +90 deg about x; then the bear's front (+z in the file) faces +x.
        orientation = p.getQuaternionFromEuler((math.pi / 2, 0.0, yaw + math.pi / 2))
        rot = np.asarray(p.getMatrixFromQuaternion(orientation)).reshape(3, 3)
        bottom_centre = np.array([(lo[0] + hi[0]) / 2, lo[1], (lo[2] + hi[2]) / 2]) * scale
        offset = rot @ bottom_centre
        half = np.array([hi[0] - lo[0], hi[2] - lo[2]]) * scale / 2
        radius = float(np.max(half))
        col = p.createCollisionShape(
            p.GEOM_CYLINDER,
            radius=radius,
            height=TARGET_HEIGHT_M,
            collisionFramePosition=(0.0, 0.0, TARGET_HEIGHT_M / 2),
            physicsClientId=self.cid,
        )
        vis = p.createVisualShape(
            p.GEOM_MESH,
            fileName=str(mesh),
            meshScale=(scale, scale, scale),
            rgbaColor=assets.TEDDY_RGBA,
            visualFramePosition=(-offset).tolist(),
            visualFrameOrientation=orientation,
            physicsClientId=self.cid,
        )
        body = self._body(vis, col, (x, y, 0.0), 0.0)
        return self._register(Body(body, "target", name, x, y, yaw, radius))

    def remove(self, body_id: int) -> None:
        if body_id in self.bodies:
            self.p.removeBody(body_id, physicsClientId=self.cid)
            del self.bodies[body_id]
            self._lut = None
            self.version += 1


def wall_boxes(rects: Sequence[Rect], resolution: float, height: float) -> list[Box]:
    """The boxes of wall rectangles, floor to ``height``, in the wall grid's frame."""
    res = resolution
    return [(r.ix0 * res, r.iy0 * res, 0.0, r.ix1 * res, r.iy1 * res, height) for r in rects]


def _shelf_parts(lx: float, ly: float, lz: float) -> list[Box]:
    """Four corner posts and three boards: a shelf unit you can see through."""
    post = min(0.05, lx / 6, ly / 6)
    board = 0.03
    parts: list[Box] = []
    for sx in (-1, 1):
        for sy in (-1, 1):
            cx, cy = sx * (lx / 2 - post / 2), sy * (ly / 2 - post / 2)
            parts.append((cx - post / 2, cy - post / 2, 0.0, cx + post / 2, cy + post / 2, lz))
    for z in (0.1, lz / 2, lz - board):
        parts.append((-lx / 2, -ly / 2, z, lx / 2, ly / 2, z + board))
    return parts


def _obj_bounds(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned bounds of an OBJ's vertices."""
    rows = [line.split()[1:4] for line in path.read_text().splitlines() if line.startswith("v ")]
    verts = np.asarray(rows, dtype=np.float64)
    return verts.min(axis=0), verts.max(axis=0)
