"""Wave front: the paper's probability wave, the baseline distance of every pair.

The discretised wave equation of the paper's appendix (leapfrog in time, 5-point Laplacian,
``psi' = 2 psi - psi_prev + nu^2 lap(psi)`` with ``nu = c dt / dx``) runs on the free cells
of the evaluation grid; a neighbour that is a wall takes no part in the Laplacian
(``k = 0``), which is the reflecting condition ``grad psi . n = 0``. At t = 0 ``psi`` is a
Gaussian at the source (sigma = robot radius / 2, RoboSim2D's ``source_field``), normalised
to 1, at rest. Each tick negative values are cut to 0 (as RoboSim2D does, so psi stays a
density) and ``psi`` is multiplied by an inverse Gaussian ``1 - exp(-d^2 / 2 s^2)`` centred
at the target: what it removes is the probability of arriving in that tick.

Outputs, in metres of travel (ticks x ``nu dx``): the first arrival (drained mass passes
``arrival_threshold``) is ``D_baseline``; the arrival distribution's mean and std are the
expected travel. The run stops when less than ``vanish_threshold`` is left or at
``max_travel_m``. Cutting the negative wake of the 2-D wave adds probability, so the field is
not conserved: as in RoboSim2D the mass "left" is 1 minus what has drained, and the drained
amounts up to that point are the arrival distribution (scaling the field back instead damps
the front and delays the first arrival by metres). Because of that cut the expected travel
depends on the time step (``courant`` 0.5 gives about 0.6 times the travel of RoboSim2D's
0.25, the default); the first arrival hardly does. The field lives on the free cells
connected to the source only; one tick is one sparse matrix-vector product and a few vector
operations (about 0.2 ms on PERC).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from scipy.sparse import csr_matrix

from rover_fw.eval.baselines.common import BaselineSettings
from rover_fw.eval.grid import EvalGrid, Point
from rover_fw.eval.trial import TrialResult, TrialSpec


@dataclass(frozen=True)
class WaveOutcome:
    """What one wave-front run measured; distances in metres of travel."""

    first_arrival_m: float  # inf if the threshold was never reached
    mean_m: float
    std_m: float
    coverage: float  # drained (arrived) mass, 0..1
    bins_m: np.ndarray  # histogram bin centres
    mass: np.ndarray  # arrived mass per bin
    travel_m: float  # how far the wave ran
    stop: str


def _operator(grid: EvalGrid, source: Point, courant: float) -> tuple[np.ndarray, csr_matrix]:
    """Free cells 4-connected to the source (the stencil's reach) as ``(iy, ix)`` rows, and
    the leapfrog operator ``M = 2 I + nu^2 L`` on them, with ``L`` the 5-point Laplacian
    whose wall neighbours are left out (``k = 0``: reflection)."""
    grid.require_free("source", source)
    labels, _ = ndimage.label(grid.free)
    ix, iy = grid.to_cell(*source)
    region = labels == labels[iy, ix]
    cells = np.argwhere(region)
    n = len(cells)
    index = np.full((region.shape[0] + 2, region.shape[1] + 2), -1, dtype=np.int64)
    index[cells[:, 0] + 1, cells[:, 1] + 1] = np.arange(n)
    rows, cols = [], []
    for dy, dx in ((0, 1), (0, -1), (1, 0), (-1, 0)):
        nb = index[cells[:, 0] + 1 + dy, cells[:, 1] + 1 + dx]
        rows.append(np.flatnonzero(nb >= 0))
        cols.append(nb[nb >= 0])
    r, c = np.concatenate(rows), np.concatenate(cols)
    free_neighbours = np.bincount(r, minlength=n)
    nu2 = courant**2
    op = csr_matrix(
        (
            np.concatenate([np.full(r.size, nu2), 2.0 - nu2 * free_neighbours]),
            (np.concatenate([r, np.arange(n)]), np.concatenate([c, np.arange(n)])),
        ),
        shape=(n, n),
    )
    return cells, op


def simulate(
    grid: EvalGrid,
    source: Point,
    target: Point,
    settings: BaselineSettings,
    until_arrival: bool = False,
) -> WaveOutcome:
    """Run the wave from ``source`` and drain it at ``target`` (see the module doc)."""
    cells, op = _operator(grid, source, settings.courant)
    x, y = grid.to_xy(cells[:, 1], cells[:, 0])
    sigma_s = settings.source_sigma_m or grid.radius_m / 2
    sigma_d = settings.drain_sigma_m or sigma_s
    psi = np.exp(-((x - source[0]) ** 2 + (y - source[1]) ** 2) / (2 * sigma_s**2))
    psi /= psi.sum()
    prev = psi.copy()
    # the drain acts only where it removes more than 1e-12: cells near the target
    hold = np.exp(-((x - target[0]) ** 2 + (y - target[1]) ** 2) / (2 * sigma_d**2))
    near = np.flatnonzero(hold > 1e-12)
    if near.size == 0:
        raise ValueError(f"target {target} is not near the free region of the source {source}")
    take = hold[near]
    per_tick = settings.courant * grid.resolution
    n_max = int(settings.max_travel_m / per_tick)
    drained = np.zeros(n_max + 1)
    left, first, stop, n = 1.0, math.inf, "distance limit", 0
    for n in range(1, n_max + 1):
        nxt = op @ psi
        nxt -= prev
        np.maximum(nxt, 0.0, out=nxt)
        arrived = nxt[near] * take
        nxt[near] -= arrived
        drained[n] = float(arrived.sum())
        left -= drained[n]
        prev, psi = psi, nxt
        if first == math.inf and 1.0 - left >= settings.arrival_threshold:
            first = n * per_tick
            if until_arrival:
                stop = "arrived"
                break
        if left < settings.vanish_threshold:
            stop = "drained"
            break
    total = 1.0 - left  # may pass 1 by a last tick's worth; the mean and std use it all
    drained = drained[: n + 1]
    t = np.arange(n + 1) * per_tick
    mean = float(np.sum(t * drained) / total) if total > 0 else math.inf
    std = float(math.sqrt(np.sum((t - mean) ** 2 * drained) / total)) if total > 0 else math.inf
    per_bin = max(1, round(settings.wave_bin_m / per_tick))
    starts = np.arange(0, n + 1, per_bin)
    mass = np.add.reduceat(drained, starts)
    centres = (starts + 0.5 * per_bin) * per_tick
    return WaveOutcome(first, mean, std, min(total, 1.0), centres, mass, n * per_tick, stop)


def first_arrival_m(
    grid: EvalGrid, source: Point, target: Point, settings: BaselineSettings
) -> float:
    """``D_baseline``: the first-arrival travel of the wave, stopping the run there."""
    return simulate(grid, source, target, settings, until_arrival=True).first_arrival_m


def run(spec: TrialSpec, grid: EvalGrid, settings: BaselineSettings) -> TrialResult:
    """A full run: path length = expected travel (mean arrival); ``extra`` holds the first
    arrival (``D_baseline``), std, coverage and the arrival histogram (bins with mass)."""
    t0 = time.perf_counter()
    out = simulate(grid, spec.source_xy, spec.target_xy, settings)
    success = math.isfinite(out.first_arrival_m)
    nz = out.mass > 1e-12
    return TrialResult(
        spec=spec,
        success=success,
        path_length_m=out.mean_m if success else math.inf,
        reason=f"wave {out.stop} after {out.travel_m:.1f} m",
        duration_s=time.perf_counter() - t0,
        extra={
            "first_arrival_m": out.first_arrival_m if success else None,
            "travel_mean_m": out.mean_m if success else None,
            "travel_std_m": out.std_m if success else None,
            "coverage": out.coverage,
            "wave_travel_m": out.travel_m,
            "arrival_bins_m": [round(float(v), 4) for v in out.bins_m[nz]],
            "arrival_mass": [float(v) for v in out.mass[nz]],
        },
    )
