"""The evaluation grid: the map the simulator loads, seen by a disc-shaped robot.

Every baseline and the shortest-path reference work on one configuration space (C-space):
the map's walls, unknown cells counted as walls (as RoboSim2D and ``sim_hal`` do), inflated
by the robot radius, so the robot becomes a point that may stand on any free cell. A cell is
inflated when its centre lies closer than ``radius`` to a wall cell's centre (Euclidean
distance transform), the disc kernel of RoboSim2D's ``World.padMap``.

Motion is checked on that grid by sampling a segment every quarter cell; the geodesic is a
Dijkstra search on the 8-connected free cells followed by line-of-sight shortening of the
found path (string pulling), which removes the up-to-8.2 % excess of 8-connected grid
metrics. See docs/eval.md.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np
from scipy import ndimage
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from hal.yamlio import YamlError, load_yaml_file
from rover_fw.eval.trial import TrialSpec
from sim_hal.world.geodesic import grid_graph
from sim_hal.world.occupancy import MapError, OccupancyMap, load_map

DEFAULT_RADIUS_M = 0.25  # RoboSim2D's tools/batch.py runs every method with radius=0.25

Point = tuple[float, float]


class PointError(ValueError):
    """A source or target the robot cannot stand on (in a wall or off the map)."""


@dataclass
class EvalGrid:
    """C-space of ``occupancy`` for a robot of ``radius_m``; row 0 is the lowest y."""

    occupancy: OccupancyMap
    radius_m: float = DEFAULT_RADIUS_M
    walls: np.ndarray = field(init=False, repr=False)  # unknown counts as a wall
    free: np.ndarray = field(init=False, repr=False)  # where the robot centre may be
    _free_flat: np.ndarray = field(init=False, repr=False)
    _obstacle_flat: np.ndarray = field(init=False, repr=False)
    _dist_cache: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = field(
        init=False, repr=False, default_factory=dict
    )

    def __post_init__(self) -> None:
        self.walls = self.occupancy.blocked("occupied")
        # Distance (m) from each cell centre to the nearest wall cell centre.
        clearance = ndimage.distance_transform_edt(~self.walls) * self.resolution
        # A centre exactly ``radius`` from a wall centre touches it, which is allowed.
        free = clearance >= self.radius_m - 1e-9
        # Free slivers under three cells wide (a gap barely wider than the robot) go: a
        # 0.1 m step cannot thread them, and a wall follower slipped through onto the
        # obstacle beyond (docs/eval.md).
        self.free = close_diagonal_gaps(ndimage.binary_opening(free, np.ones((3, 3), bool)))
        # One blocked cell of border so clamped off-map lookups read as walls.
        self._free_flat = np.pad(self.free, 1, constant_values=False).ravel()
        # Which obstacle (8-connected blocked region, the border joined to what touches it)
        # each cell belongs to: a wall follower keeps to one.
        self._obstacle_flat = ndimage.label(~self._free_flat.reshape(np.add(self.shape, 2)),
                                            np.ones((3, 3), bool))[0].ravel()  # fmt: skip

    @property
    def resolution(self) -> float:
        return self.occupancy.resolution

    @property
    def shape(self) -> tuple[int, int]:
        return self.free.shape  # type: ignore[return-value]

    # --- metres <-> cells -------------------------------------------------------------

    def local(self, x: np.ndarray | float, y: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """World metres -> grid units (cells, fractional; cell ``i`` spans ``[i, i+1)``)."""
        lx, ly = self.occupancy.world_to_local(x, y)
        return np.asarray(lx) / self.resolution, np.asarray(ly) / self.resolution

    def to_cell(self, x: float, y: float) -> tuple[int, int]:
        """``(ix, iy)`` of the cell holding world point ``(x, y)`` (may be off the grid)."""
        gx, gy = self.local(x, y)
        return math.floor(gx), math.floor(gy)

    def to_xy(self, ix: np.ndarray | int, iy: np.ndarray | int) -> tuple[np.ndarray, np.ndarray]:
        """World metres of cell centres."""
        x, y = self.occupancy.cell_center(ix, iy)
        return np.asarray(x, dtype=float), np.asarray(y, dtype=float)

    def free_at(self, x: np.ndarray | float, y: np.ndarray | float) -> np.ndarray:
        """Whether the robot centre may stand at world points ``(x, y)`` (vectorised)."""
        gx, gy = self.local(x, y)
        return self._free_grid_units(gx, gy)

    def _free_grid_units(self, gx: np.ndarray, gy: np.ndarray) -> np.ndarray:
        return self._free_flat[self._flat_index(gx, gy)]

    def _flat_index(self, gx: np.ndarray, gy: np.ndarray) -> np.ndarray:
        h, w = self.shape
        ix = np.clip(np.floor(gx).astype(np.int64) + 1, 0, w + 1)
        iy = np.clip(np.floor(gy).astype(np.int64) + 1, 0, h + 1)
        return iy * (w + 2) + ix

    def require_free(self, name: str, xy: Point) -> None:
        """Raise :class:`PointError` unless the robot can stand at ``xy``."""
        if not bool(self.free_at(*xy)):
            raise PointError(
                f"point {name} {xy} is not free for a robot of radius {self.radius_m} m "
                f"on {self.occupancy.source or 'this map'}"
            )

    # --- motion checks -----------------------------------------------------------------

    def free_runs(self, start: Point, headings: np.ndarray, max_len_m: float) -> np.ndarray:
        """Free straight-line distance from ``start`` along each heading (rad), up to
        ``max_len_m``: the length before the first sample (every quarter cell) that
        leaves the free space. Vectorised over headings."""
        return self.cast(start, headings, max_len_m)[0]

    def cast(
        self, start: Point, headings: np.ndarray, max_len_m: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`free_runs`, and the obstacle each ray meets within ``max_len_m`` (an id
        shared by all cells of one connected obstacle; 0 where the ray stays free)."""
        h = self.resolution / 4
        n = max(1, math.ceil(max_len_m / h))
        s = np.minimum(np.arange(1, n + 1) * h, max_len_m)  # sample distances
        gx0, gy0 = self.local(*start)
        ca, sa = self._local_dirs(np.atleast_1d(np.asarray(headings, dtype=float)))
        idx = self._flat_index(
            gx0 + np.outer(ca, s) / self.resolution, gy0 + np.outer(sa, s) / self.resolution
        )
        ok = self._free_flat[idx]
        clear = ok.all(axis=1)
        first_bad = np.where(clear, n, np.argmin(ok, axis=1))
        run = np.where(first_bad > 0, s[np.maximum(first_bad - 1, 0)], 0.0)
        rows = np.arange(len(idx))
        met = np.where(clear, 0, self._obstacle_flat[idx[rows, np.minimum(first_bad, n - 1)]])
        return np.where(clear, max_len_m, run), met

    def steps_free(self, start: Point, headings: np.ndarray, step_m: float) -> np.ndarray:
        """Whether a straight step of ``step_m`` along each heading stays free."""
        return self.free_runs(start, headings, step_m) >= step_m - 1e-12

    def segments_free(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Whether each straight move ``a[i] -> b[i]`` (world metres, shape (n, 2)) stays
        free, both ends included; sampled every quarter cell, vectorised over moves."""
        a, b = np.atleast_2d(a), np.atleast_2d(b)
        ga = np.stack(self.local(a[:, 0], a[:, 1]), axis=1)
        gb = np.stack(self.local(b[:, 0], b[:, 1]), axis=1)
        n = np.maximum(1, np.ceil(4 * np.hypot(*(gb - ga).T)).astype(np.int64))
        t = np.minimum(np.arange(int(n.max()) + 1)[None, :] / n[:, None], 1.0)
        g = ga[:, None, :] + t[:, :, None] * (gb - ga)[:, None, :]
        return self._free_grid_units(g[..., 0], g[..., 1]).all(axis=1)

    def segment_free(self, a: Point, b: Point) -> bool:
        """Whether the straight move ``a -> b`` stays in free space."""
        return bool(self.segments_free(np.array([a]), np.array([b]))[0])

    def _local_dirs(self, ang: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World headings -> unit vectors in the grid's axes (maps may carry a yaw)."""
        yaw = self.occupancy.origin[2]
        return np.cos(ang - yaw), np.sin(ang - yaw)

    # --- geodesic ----------------------------------------------------------------------

    @cached_property
    def _graph(self) -> tuple[np.ndarray, csr_matrix]:
        """Node index per free cell (-1 elsewhere) and the 8-connected sparse graph
        (:func:`sim_hal.world.geodesic.grid_graph`: paths never cut a wall corner)."""
        return grid_graph(self.free, self.resolution)

    def _distances_from(self, cell: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
        """Dijkstra distances and predecessors from one free cell (cached per cell)."""
        if cell not in self._dist_cache:
            node, graph = self._graph
            ix, iy = cell
            dist, pred = dijkstra(graph, directed=False, indices=int(node[iy, ix]),
                                  return_predecessors=True)  # fmt: skip
            self._dist_cache[cell] = (dist, pred)
        return self._dist_cache[cell]

    def shortest_path(self, a: Point, b: Point, reach_m: float = 0.0) -> list[Point] | None:
        """Shortest collision-free path ``a -> b`` in world metres, or None if unreachable.

        The robot centre must stay free; the last leg, straight to ``b`` from a free point
        within ``reach_m`` of it, need not (a target by a wall: the robot stops at arm's
        length, as every baseline does at its goal radius). Dijkstra on the 8-connected free
        cells, then :meth:`_pull_string`."""
        self.require_free("source", a)
        node, _ = self._graph
        dist, pred = self._distances_from(self.to_cell(*a))
        end = self._nearest_end(node, dist, b, reach_m)
        if end is None:
            return None
        chain = [end]
        while pred[chain[-1]] >= 0:
            chain.append(int(pred[chain[-1]]))
        iy, ix = np.nonzero(self.free)  # node k is the k-th free cell in row-major order
        cx, cy = self.to_xy(ix[chain[::-1]], iy[chain[::-1]])
        centres = list(zip(cx.tolist(), cy.tolist(), strict=True))
        b_free = bool(self.free_at(*b)) and self.to_cell(*b) == (int(ix[end]), int(iy[end]))
        last = b if b_free else centres[-1]
        pts = self._pull_string([a, *centres[1:-1], last])
        return pts if b_free else [*pts, b]

    def _nearest_end(
        self, node: np.ndarray, dist: np.ndarray, b: Point, reach_m: float
    ) -> int | None:
        """The free node that minimises path + straight leg to ``b`` within ``reach_m``."""
        ix, iy = self.to_cell(*b)
        if self.free_at(*b) and 0 <= ix < self.shape[1] and 0 <= iy < self.shape[0]:
            own = int(node[iy, ix])
            if reach_m <= 0 or math.isfinite(dist[own]):
                return own if math.isfinite(dist[own]) else None
        if reach_m <= 0:
            raise PointError(f"point {b} is not free for a robot of radius {self.radius_m} m")
        k = math.ceil(reach_m / self.resolution) + 1
        h, w = self.shape
        ys, xs = np.mgrid[max(0, iy - k) : min(h, iy + k + 1), max(0, ix - k) : min(w, ix + k + 1)]
        cx, cy = self.to_xy(xs, ys)
        leg = np.hypot(cx - b[0], cy - b[1])
        nodes = node[ys, xs]
        ok = (nodes >= 0) & (leg <= reach_m)
        if not ok.any():
            return None
        cost = np.where(ok, dist[np.maximum(nodes, 0)] + leg, np.inf)
        best = int(np.argmin(cost))
        return int(nodes.flat[best]) if math.isfinite(cost.flat[best]) else None

    def _pull_string(self, pts: list[Point]) -> list[Point]:
        """Shorten a grid path through line of sight, keeping vertices on its points.

        Greedy pulling (from each kept point on to the last one before the first out of
        sight), then relaxation: each kept vertex slides along the original points between
        its neighbours to where its two legs are shortest, or goes where its neighbours see
        each other."""
        chain = np.asarray(pts, dtype=float)
        keep = [0]
        while keep[-1] < len(chain) - 1:
            i = keep[-1]
            seen = self.segments_free(np.repeat(chain[i : i + 1], len(chain) - i - 1, 0),
                                      chain[i + 1 :])  # fmt: skip
            blocked = np.flatnonzero(~seen)
            keep.append(i + max(1, int(blocked[0]) if blocked.size else len(seen)))
        changed = True
        while changed:
            changed = False
            k = 1
            while k < len(keep) - 1:
                lo, hi = keep[k - 1], keep[k + 1]
                if self.segment_free(chain[lo], chain[hi]):
                    del keep[k]
                    changed = True
                    continue
                cand = np.arange(lo + 1, hi)
                ok = self.segments_free(np.repeat(chain[lo : lo + 1], cand.size, 0), chain[cand])
                ok &= self.segments_free(chain[cand], np.repeat(chain[hi : hi + 1], cand.size, 0))
                cost = np.where(
                    ok,
                    np.hypot(*(chain[cand] - chain[lo]).T) + np.hypot(*(chain[hi] - chain[cand]).T),
                    np.inf,
                )
                best = int(cand[np.argmin(cost)])
                here = math.dist(chain[lo], chain[keep[k]]) + math.dist(chain[keep[k]], chain[hi])
                if best != keep[k] and cost.min() < here - 1e-9:
                    keep[k] = best
                    changed = True
                k += 1
        return [(float(chain[i, 0]), float(chain[i, 1])) for i in keep]

    def geodesic_m(self, a: Point, b: Point, reach_m: float = 0.0) -> float:
        """Length (m) of :meth:`shortest_path`; inf where ``b`` cannot be reached."""
        path = self.shortest_path(a, b, reach_m)
        if path is None:
            return math.inf
        return float(sum(math.dist(p, q) for p, q in itertools.pairwise(path)))


def close_diagonal_gaps(free: np.ndarray) -> np.ndarray:
    """Block free cells that meet only at a corner between two wall cells.

    Such a pair is a passage of zero width: a sampled straight move could slip through
    the shared corner, which no robot can. Repeated until none is left."""
    free = free.copy()
    while True:
        a, b = free[:-1, :-1], free[1:, 1:]  # one diagonal of each 2 x 2 block
        c, d = free[:-1, 1:], free[1:, :-1]  # the other
        main = a & b & ~c & ~d
        anti = c & d & ~a & ~b
        if not (main.any() or anti.any()):
            return free
        a &= ~main
        b &= ~main
        c &= ~anti
        d &= ~anti


def load_grid(map_yaml: str | Path, radius_m: float = DEFAULT_RADIUS_M) -> EvalGrid:
    """The grid of a map_server YAML, read by the simulator's own loader."""
    return EvalGrid(load_map(map_yaml), radius_m)


# --- named points ----------------------------------------------------------------------


@dataclass(frozen=True)
class Pair:
    """One ordered source -> target task of a manifest."""

    source: str
    target: str
    source_xy: Point
    target_xy: Point

    def spec(self, method: str, seed: int = 0, **options: object) -> TrialSpec:
        return TrialSpec(
            method=method,
            source=self.source,
            target=self.target,
            source_xy=self.source_xy,
            target_xy=self.target_xy,
            seed=seed,
            options=tuple(sorted(options.items())),
        )


@dataclass(frozen=True)
class Manifest:
    """Named source (SRC) and destination (DST) points, RoboSim2D's ``manifest.yaml``."""

    sources: dict[str, Point]
    targets: dict[str, Point]

    def pairs(self) -> list[Pair]:
        """Every SRC[a] -> DST[b] with a != b, in file order (5 x 4 = 20 on PERC)."""
        return [
            Pair(a, b, pa, pb)
            for a, pa in self.sources.items()
            for b, pb in self.targets.items()
            if a != b
        ]

    def select(self, names: list[str]) -> list[Pair]:
        """The pairs named ``SRC:DST``, in file order; ValueError naming any the manifest
        does not pair (rerun a few missions of a sweep without a manifest of their own)."""
        pairs = self.pairs()
        known = {f"{p.source}:{p.target}": p for p in pairs}
        unknown = [n for n in names if n not in known]
        if unknown:
            raise ValueError(
                f"no pair {', '.join(map(repr, unknown))} in the manifest; its pairs are "
                + ", ".join(known)
            )
        return [p for key, p in known.items() if key in names]

    def points(self) -> Iterator[tuple[str, Point]]:
        for kind, table in (("SRC", self.sources), ("DST", self.targets)):
            for name, xy in table.items():
                yield f"{kind}.{name}", xy


def load_manifest(path: str | Path) -> Manifest:
    """Read ``SRC:``/``DST:`` mappings of name -> [x, y] (map metres)."""
    try:
        doc = load_yaml_file(path)
    except YamlError as exc:
        raise MapError(str(exc)) from None
    data = doc.data if isinstance(doc.data, dict) else {}
    tables: list[dict[str, Point]] = []
    for key in ("SRC", "DST"):
        table = data.get(key)
        if not isinstance(table, dict) or not table:
            raise MapError(f"{doc.where([key])}: expected a {key}: mapping of name -> [x, y]")
        points: dict[str, Point] = {}
        for name, xy in table.items():
            if (
                not isinstance(xy, list | tuple)
                or len(xy) != 2
                or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in xy)
            ):
                raise MapError(f"{doc.where([key, name])}: {key}.{name}: expected [x, y]")
            points[str(name)] = (float(xy[0]), float(xy[1]))
        tables.append(points)
    return Manifest(*tables)
