"""Shortest paths over free grid cells: the graph both the world's places and the evaluation use.

Cells are nodes, 8-connected, edges weighted by the centre distance; a diagonal edge
needs both side cells free, so a path never cuts a wall corner. Distances come from
SciPy's Dijkstra.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import dijkstra


def grid_graph(free: np.ndarray, resolution: float) -> tuple[np.ndarray, csr_matrix]:
    """Node index per free cell (-1 elsewhere; row-major order) and the sparse graph."""
    h, w = free.shape
    node = np.full((h, w), -1, dtype=np.int64)
    node[free] = np.arange(int(free.sum()))
    padded = np.pad(free, 1, constant_values=False)

    def shifted(dy: int, dx: int) -> np.ndarray:
        return padded[1 + dy : 1 + dy + h, 1 + dx : 1 + dx + w]

    rows, cols, weights = [], [], []
    for dy, dx in ((0, 1), (1, 0), (1, 1), (1, -1)):
        ok = free & shifted(dy, dx)
        if dx and dy:  # no corner cutting
            ok &= shifted(dy, 0) & shifted(0, dx)
        iy, ix = np.nonzero(ok)
        rows.append(node[iy, ix])
        cols.append(node[iy + dy, ix + dx])
        weights.append(np.full(iy.size, resolution * math.hypot(dx, dy)))
    n = int(free.sum())
    graph = coo_matrix(
        (np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)
    ).tocsr()
    return node, graph


def path_distances(free: np.ndarray, resolution: float, cell: tuple[int, int]) -> np.ndarray:
    """Metres by path from ``cell`` (ix, iy; free) to every cell; inf where unreachable."""
    node, graph = grid_graph(free, resolution)
    ix, iy = cell
    dist = dijkstra(graph, directed=False, indices=int(node[iy, ix]))
    out = np.full(free.shape, np.inf)
    out[free] = dist
    return out
