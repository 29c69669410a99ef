"""ROS ``map_server`` maps (YAML + ``.pgm``/``.png``) read into an occupancy grid.

The semantics follow map_server's image loader so a map that works in Nav2
builds the same world here:

- each pixel's colour channels are averaged; ``occ = (255 - v) / 255``, or
  ``v / 255`` when ``negate`` is set;
- ``trinary`` (default): ``occ >= occupied_thresh`` is occupied,
  ``occ <= free_thresh`` free, anything between unknown;
- ``scale``: as trinary for the two ends; the graded cells between them and
  every pixel with alpha < 255 are unknown (a world needs a yes/no wall);
- ``raw``: the pixel value is the occupancy in percent, 255 (= -1) unknown.

``origin`` ``[x, y, yaw]`` is the pose of the lower-left pixel in the world;
``resolution`` metres per pixel. The grid is stored with row 0 at the *bottom*
(lowest y), i.e. the image flipped, so ``grid[iy, ix]`` follows the axes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import cv2
import numpy as np

from hal.yamlio import YamlDocument, YamlError, load_yaml_file

FREE = 0
OCCUPIED = 1
UNKNOWN = -1

MapMode = Literal["trinary", "scale", "raw"]
UnknownRule = Literal["occupied", "free"]


class MapError(ValueError):
    """A map YAML or image that cannot be used; the message names the file, line and key."""


@dataclass(frozen=True)
class OccupancyMap:
    """Cells of ``FREE``/``OCCUPIED``/``UNKNOWN`` with the map's placement in the world."""

    grid: np.ndarray  # int8, H x W, row 0 = lowest y
    resolution: float  # metres per cell
    origin: tuple[float, float, float]  # x, y, yaw of the lower-left cell's corner
    source: str = ""
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def height(self) -> int:
        return int(self.grid.shape[0])

    @property
    def width(self) -> int:
        return int(self.grid.shape[1])

    @property
    def size_m(self) -> tuple[float, float]:
        return self.width * self.resolution, self.height * self.resolution

    def blocked(self, unknown: UnknownRule = "occupied") -> np.ndarray:
        """Boolean mask of the cells that become walls; unknown cells follow ``unknown``."""
        if unknown == "occupied":
            return self.grid != FREE
        return self.grid == OCCUPIED

    def local_to_world(self, lx: np.ndarray | float, ly: np.ndarray | float) -> tuple[Any, Any]:
        """Map-frame metres (from the lower-left corner) to world metres, applying the yaw."""
        ox, oy, yaw = self.origin
        c, s = math.cos(yaw), math.sin(yaw)
        return ox + c * lx - s * ly, oy + s * lx + c * ly

    def world_to_local(self, x: np.ndarray | float, y: np.ndarray | float) -> tuple[Any, Any]:
        ox, oy, yaw = self.origin
        c, s = math.cos(yaw), math.sin(yaw)
        dx, dy = np.subtract(x, ox), np.subtract(y, oy)
        return c * dx + s * dy, -s * dx + c * dy

    def cell_center(self, ix: np.ndarray | int, iy: np.ndarray | int) -> tuple[Any, Any]:
        """World coordinates of the centre of cell ``(ix, iy)``."""
        r = self.resolution
        return self.local_to_world((np.asarray(ix) + 0.5) * r, (np.asarray(iy) + 0.5) * r)

    def cell_of(self, x: float, y: float) -> tuple[int, int] | None:
        """``(ix, iy)`` of the cell holding world point ``(x, y)``, or None off the map."""
        lx, ly = self.world_to_local(x, y)
        ix, iy = math.floor(lx / self.resolution), math.floor(ly / self.resolution)
        if 0 <= ix < self.width and 0 <= iy < self.height:
            return ix, iy
        return None

    def state_at(self, x: float, y: float) -> int:
        """``FREE``/``OCCUPIED``/``UNKNOWN`` at a world point; off the map counts as unknown."""
        cell = self.cell_of(x, y)
        return UNKNOWN if cell is None else int(self.grid[cell[1], cell[0]])

    def downsampled(self, factor: int) -> OccupancyMap:
        """Merge ``factor`` x ``factor`` blocks: occupied wins, then unknown, then free.

        Occupied wins so thin walls survive; the map is padded with unknown cells
        to a multiple of ``factor``.
        """
        if factor <= 1:
            return self
        h, w = self.grid.shape
        ph, pw = -h % factor, -w % factor
        g = np.pad(self.grid, ((0, ph), (0, pw)), constant_values=UNKNOWN)
        blocks = g.reshape(g.shape[0] // factor, factor, g.shape[1] // factor, factor)
        occupied = (blocks == OCCUPIED).any(axis=(1, 3))
        unknown = (blocks == UNKNOWN).any(axis=(1, 3))
        out = np.full(occupied.shape, FREE, dtype=np.int8)
        out[unknown] = UNKNOWN
        out[occupied] = OCCUPIED
        return OccupancyMap(out, self.resolution * factor, self.origin, self.source, self.meta)


def _fail(doc: YamlDocument, key: str, why: str) -> MapError:
    return MapError(f"{doc.where([key])}: map key {key!r}: {why}")


def _number(doc: YamlDocument, data: dict[str, Any], key: str, default: float | None) -> float:
    if key not in data:
        if default is None:
            raise _fail(doc, key, "missing (required by map_server)")
        return default
    value = data[key]
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise _fail(doc, key, f"got {value!r}, expected a number")
    return float(value)


def _read_image(doc: YamlDocument, path: Path) -> np.ndarray:
    if not path.is_file():
        raise _fail(doc, "image", f"image file {str(path)!r} does not exist")
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise _fail(doc, "image", f"cannot decode {str(path)!r} as an image")
    return image


def _occupancy(
    image: np.ndarray, mode: MapMode, negate: bool, occ_th: float, free_th: float
) -> np.ndarray:
    """map_server's per-pixel classification; returns an int8 grid in image row order."""
    alpha = None
    if image.ndim == 3:
        channels = image.shape[2]
        if channels in (2, 4):
            alpha = image[:, :, -1]
            image = image[:, :, :-1]
        value = image.astype(np.float64).mean(axis=2)
    else:
        value = image.astype(np.float64)
    full = float(np.iinfo(image.dtype).max) if image.dtype.kind == "u" else 255.0
    if alpha is not None:
        alpha_full = alpha >= (np.iinfo(alpha.dtype).max if alpha.dtype.kind == "u" else 255)
    grid = np.full(value.shape, UNKNOWN, dtype=np.int8)
    if mode == "raw":
        pct = np.rint(value * (255.0 / full))
        grid[pct <= free_th * 100.0] = FREE
        grid[(pct >= occ_th * 100.0) & (pct <= 100.0)] = OCCUPIED
        return grid
    occ = value / full if negate else (full - value) / full
    grid[occ <= free_th] = FREE
    grid[occ >= occ_th] = OCCUPIED
    if mode == "scale" and alpha is not None:
        grid[~alpha_full] = UNKNOWN
    return grid


def load_map(yaml_path: str | Path) -> OccupancyMap:
    """Read a map_server YAML and its image; :class:`MapError` names the bad key."""
    try:
        doc = load_yaml_file(yaml_path)
    except YamlError as exc:
        raise MapError(str(exc)) from None
    data = doc.data
    if not isinstance(data, dict):
        raise MapError(f"{doc.source}: a map YAML must be a mapping, got {type(data).__name__}")
    image_name = data.get("image")
    if not isinstance(image_name, str) or not image_name.strip():
        raise _fail(doc, "image", f"got {image_name!r}, expected the image file name")
    resolution = _number(doc, data, "resolution", None)
    if resolution <= 0:
        raise _fail(doc, "resolution", f"got {resolution}, expected metres per pixel > 0")
    origin = data.get("origin")
    if (
        not isinstance(origin, list)
        or len(origin) != 3
        or not all(
            isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
            for v in origin
        )
    ):
        raise _fail(doc, "origin", f"got {origin!r}, expected [x, y, yaw] (finite numbers)")
    occ_th = _number(doc, data, "occupied_thresh", 0.65)
    free_th = _number(doc, data, "free_thresh", 0.196)
    if not 0.0 <= free_th < occ_th <= 1.0:
        raise _fail(
            doc,
            "free_thresh" if "free_thresh" in data else "occupied_thresh",
            f"need 0 <= free_thresh ({free_th}) < occupied_thresh ({occ_th}) <= 1",
        )
    negate_raw = data.get("negate", 0)
    if negate_raw not in (0, 1, True, False):
        raise _fail(doc, "negate", f"got {negate_raw!r}, expected 0 or 1")
    mode = data.get("mode", "trinary")
    if mode not in ("trinary", "scale", "raw"):
        raise _fail(doc, "mode", f"got {mode!r}, expected trinary, scale or raw")
    image_path = Path(image_name)
    if not image_path.is_absolute():
        image_path = Path(doc.source).parent / image_path
    image = _read_image(doc, image_path)
    grid = _occupancy(image, mode, bool(negate_raw), occ_th, free_th)
    meta = {
        "image": str(image_path),
        "mode": mode,
        "negate": bool(negate_raw),
        "occupied_thresh": occ_th,
        "free_thresh": free_th,
    }
    return OccupancyMap(
        grid=np.ascontiguousarray(grid[::-1]),
        resolution=resolution,
        origin=(float(origin[0]), float(origin[1]), float(origin[2])),
        source=str(yaml_path),
        meta=meta,
    )


def downsample_factor(resolution: float, cell_m: float) -> int:
    """Largest integer factor that keeps merged cells no coarser than ``cell_m``."""
    return max(1, math.floor(cell_m / resolution + 1e-9))
