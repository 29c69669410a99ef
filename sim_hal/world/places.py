"""Free space of a map and the named places in it.

Places come from a ``<map stem>.places.yaml`` file beside the map YAML (ours,
not map_server's), or are computed from the free space:

- ``clearest``: the free point farthest from any wall;
- ``farthest``: the reachable point farthest (straight line) from the robot;
- ``random``: a reachable point drawn with the world's seeded generator.

"Reachable" means connected to the robot through cells whose clearance admits
the robot's radius plus a margin.

A map without a places file (any ROS map a user brings) still has ``start`` and
``target`` (:func:`with_default_places`): the ends of its longest way, found by a
double sweep over the reachable cells: ``start`` is the point farthest by path from
``clearest``, ``target`` the point farthest by path from ``start``. A places file that
names only one of them gets the other the same way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import ndimage

from hal.yamlio import YamlError, load_yaml_file
from sim_hal.world.geodesic import path_distances
from sim_hal.world.occupancy import MapError, OccupancyMap

COMPUTED = ("clearest", "farthest", "random")
#: named places every map has: its places file's, else computed (with_default_places)
DEFAULTS = ("start", "target")
#: block size (m) of the path search behind the default places
PATH_BLOCK_M = 0.15


@dataclass(frozen=True)
class Place:
    name: str
    x: float
    y: float
    yaw: float | None = None  # radians; None = not specified


def places_file(map_yaml: str | Path) -> Path:
    p = Path(map_yaml)
    return p.with_name(f"{p.stem}.places.yaml")


def load_places(map_yaml: str | Path) -> dict[str, Place]:
    """Named places of a map; an absent file is no places, a malformed one an error."""
    path = places_file(map_yaml)
    if not path.is_file():
        return {}
    try:
        doc = load_yaml_file(path)
    except YamlError as exc:
        raise MapError(str(exc)) from None
    data = doc.data or {}
    places = data.get("places") if isinstance(data, dict) else None
    if not isinstance(places, dict):
        raise MapError(f"{doc.where(['places'])}: expected a 'places:' mapping of name -> x, y")
    out: dict[str, Place] = {}
    for name, spec in places.items():
        where = doc.where(["places", name])
        if not isinstance(spec, dict) or not {"x", "y"} <= set(spec):
            raise MapError(f"{where}: place {name!r} needs x and y (metres), optional yaw_deg")
        extra = set(spec) - {"x", "y", "yaw_deg"}
        if extra:
            raise MapError(f"{where}: place {name!r}: unknown keys {sorted(extra)}")
        values = [spec[k] for k in ("x", "y", "yaw_deg") if k in spec]
        if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in values):
            raise MapError(f"{where}: place {name!r}: x, y, yaw_deg must be numbers")
        yaw = math.radians(spec["yaw_deg"]) if "yaw_deg" in spec else None
        out[str(name)] = Place(str(name), float(spec["x"]), float(spec["y"]), yaw)
    return out


class FreeSpace:
    """Clearance (metres to the nearest wall cell) over a grid of wall cells."""

    def __init__(self, grid: OccupancyMap, blocked: np.ndarray) -> None:
        self.grid = grid  # placement of ``blocked``'s cells in the world
        self.blocked = blocked
        self.clearance = ndimage.distance_transform_edt(~blocked) * grid.resolution

    def clearance_at(self, x: float, y: float) -> float:
        cell = self.grid.cell_of(x, y)
        return 0.0 if cell is None else float(self.clearance[cell[1], cell[0]])

    def _centres(self, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        iy, ix = np.nonzero(mask)
        return self.grid.cell_center(ix, iy)

    def reachable(self, x: float, y: float, min_clearance: float) -> np.ndarray:
        """Cells connected to (x, y) through cells with at least ``min_clearance``."""
        ok = self.clearance >= min_clearance
        cell = self.grid.cell_of(x, y)
        if cell is None or not ok[cell[1], cell[0]]:
            raise ValueError(
                f"({x:.2f}, {y:.2f}) has less than {min_clearance:.2f} m clearance from walls"
            )
        labels, _ = ndimage.label(ok)
        return labels == labels[cell[1], cell[0]]

    def clearest(self) -> tuple[float, float]:
        iy, ix = np.unravel_index(int(np.argmax(self.clearance)), self.clearance.shape)
        x, y = self.grid.cell_center(ix, iy)
        return float(x), float(y)

    def farthest(self, x: float, y: float, min_clearance: float) -> tuple[float, float]:
        xs, ys = self._centres(self.reachable(x, y, min_clearance))
        k = int(np.argmax((xs - x) ** 2 + (ys - y) ** 2))
        return float(xs[k]), float(ys[k])

    def random(
        self, rng: np.random.Generator, x: float, y: float, min_clearance: float
    ) -> tuple[float, float]:
        xs, ys = self._centres(self.reachable(x, y, min_clearance))
        k = int(rng.integers(len(xs)))
        return float(xs[k]), float(ys[k])

    def farthest_by_path(self, x: float, y: float, min_clearance: float) -> tuple[float, float]:
        """The reachable point farthest from (x, y) by path over the reachable cells.

        The search runs on blocks of about :data:`PATH_BLOCK_M` (a block is open when any
        of its cells is reachable: two reachable cells in one block are never on both
        sides of a wall, being ``min_clearance`` from it), fast enough on a 1.7 M cell map.
        """
        reach = self.reachable(x, y, min_clearance)  # raises where (x, y) has no room
        k = max(1, int(PATH_BLOCK_M / self.grid.resolution))
        h, w = -(-reach.shape[0] // k) * k, -(-reach.shape[1] // k) * k
        fine = np.pad(reach, ((0, h - reach.shape[0]), (0, w - reach.shape[1])))
        blocks = fine.reshape(h // k, k, w // k, k).any(axis=(1, 3))
        cx, cy = self.grid.cell_of(x, y)  # type: ignore[misc]  # on the map: reachable() says so
        dist = path_distances(blocks, self.grid.resolution * k, (cx // k, cy // k))
        by, bx = np.unravel_index(int(np.argmax(np.where(blocks, dist, -1.0))), dist.shape)
        iy, ix = np.argwhere(fine[by * k : (by + 1) * k, bx * k : (bx + 1) * k])[0]
        fx, fy = self.grid.cell_center(bx * k + ix, by * k + iy)
        return float(fx), float(fy)


def with_default_places(
    free: FreeSpace, places: dict[str, Place], min_clearance: float
) -> dict[str, Place]:
    """``places`` with ``start`` and ``target`` added where they are missing (module doc)."""
    out = dict(places)
    if "start" not in out:
        x, y = free.farthest_by_path(*free.clearest(), min_clearance)
        out["start"] = Place("start", x, y)
    if "target" not in out:
        x, y = free.farthest_by_path(out["start"].x, out["start"].y, min_clearance)
        out["target"] = Place("target", x, y)
    return out
