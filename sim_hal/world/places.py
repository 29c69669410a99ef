"""Free space of a map and the named places in it.

Places come from a ``<map stem>.places.yaml`` file beside the map YAML (ours,
not map_server's), or are computed from the free space:

- ``clearest``: the free point farthest from any wall;
- ``farthest``: the reachable point farthest (straight line) from the robot;
- ``random``: a reachable point drawn with the world's seeded generator.

"Reachable" means connected to the robot through cells whose clearance admits
the robot's radius plus a margin.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import ndimage

from hal.yamlio import YamlError, load_yaml_file
from sim_hal.world.occupancy import MapError, OccupancyMap

COMPUTED = ("clearest", "farthest", "random")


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
