"""Level ray casts in legs: a Bullet ray test costs in proportion to the ray's length.

Bullet walks every part of a triangle mesh the ray's whole length passes, whatever it
hits first (on the paper's scene 163 rays of 20 m took 5.4 ms against 0.7 ms at 2 m).
So rays go out FIRST_LEG_M, then twice the last leg each time, and those that hit
stop; each leg starts OVERLAP_M before the last one ended, so a face lying on a
leg's end is not lost (a ray starting on a face does not report it).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from sim_hal.world.engine import Engine

FIRST_LEG_M = 2.0
OVERLAP_M = 0.01
MAX_RAYS_PER_BATCH = 16384  # PyBullet's limit for rayTestBatch

#: Hits to pass: (hit points N x 2, bodies N) -> which of them the ray goes on past.
PassTest = Callable[[np.ndarray, np.ndarray], np.ndarray]


def cast_level(
    engine: Engine,
    origin: tuple[float, float, float],
    directions: np.ndarray,
    reach: np.ndarray,
    *,
    mask: int,
    go_past: PassTest | None = None,
    past_m: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """First hit of each horizontal ray from ``origin`` along ``directions`` (N x 2,
    unit) within ``reach`` (N): the body (-1: none) and the distance (nan: none).

    ``go_past`` sees every hit and names those the ray continues beyond (``past_m``
    past the hit point): the hits it passes are not the ray's result.
    """
    n = len(directions)
    body = np.full(n, -1, dtype=np.int64)
    distance = np.full(n, np.nan)
    start = np.zeros(n)  # where each ray's next leg starts
    going = np.arange(n)
    leg = FIRST_LEG_M
    xy = np.asarray(origin[:2], dtype=float)
    while going.size:
        a = start[going]
        b = np.minimum(a + leg, reach[going])
        leg *= 2.0
        hit_body, t = _cast(
            engine,
            origin[2],
            xy + directions[going] * a[:, None],
            xy + directions[going] * b[:, None],
            mask,
        )
        t = a + t * (b - a)
        hit = hit_body >= 0
        passed = np.zeros(going.size, dtype=bool)
        if go_past is not None and hit.any():
            points = xy + directions[going[hit]] * t[hit, None]
            passed[hit] = go_past(points, hit_body[hit])
        done = hit & ~passed
        body[going[done]] = hit_body[done]
        distance[going[done]] = t[done]
        start[going] = np.where(hit, t + past_m, b - OVERLAP_M)
        going = going[np.where(hit, passed & (start[going] < reach[going]), b < reach[going])]
    return body, distance


def _cast(
    engine: Engine, z: float, frm: np.ndarray, to: np.ndarray, mask: int
) -> tuple[np.ndarray, np.ndarray]:
    """One leg per ray: the body hit (-1: none) and the hit fraction of the leg."""
    bodies, fractions = [], []
    for i in range(0, len(frm), MAX_RAYS_PER_BATCH):
        hits = engine.p.rayTestBatch(
            [[x, y, z] for x, y in frm[i : i + MAX_RAYS_PER_BATCH].tolist()],
            [[x, y, z] for x, y in to[i : i + MAX_RAYS_PER_BATCH].tolist()],
            collisionFilterMask=mask,
            physicsClientId=engine.client,
        )
        bodies += [h[0] for h in hits]
        fractions += [h[2] for h in hits]
    return np.asarray(bodies, dtype=np.int64), np.asarray(fractions, dtype=float)
