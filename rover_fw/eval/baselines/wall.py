"""Obstacle following shared by the Bug algorithms.

``side`` is the turn rule: ``LEFT`` (+1) turns left at an obstacle and keeps it on the right,
RoboSim2D's ``L`` variants; ``RIGHT`` (-1) mirrors it. One step is ``settings.step_m`` long
and headings are swept in ``settings.turn_deg`` increments, as in RoboSim2D's
``WallFollowing``: a free heading is bent towards the wall as far as it stays free, a blocked
one is turned away from the wall until it is free. Unlike there, the robot keeps to the
obstacle it hit (the grid labels each connected obstacle): where the step would first meet
another one, or turning away would take more than 90 degrees, the step is halved (up to
three times, as RoboSim2D's random walk halves its steps at walls). In a passage little
wider than the robot a whole step otherwise lands on the obstacle opposite and follows that
one instead, which on PERC sent Bug1 round an island for ever. A robot that finds no wall
within a step (it passed a sharp corner of the grid) turns back to its wall if it is within
four steps, where RoboSim2D goes straight on.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Callable

import numpy as np

from rover_fw.eval.baselines.common import Finished, Walker
from rover_fw.eval.grid import Point

LEFT = 1.0
RIGHT = -1.0


def first_free(w: Walker, heading: float, side: float) -> float:
    """The first heading with a free step, sweeping from ``heading`` towards ``side``."""
    fan = w.fans(heading, side)
    ok = np.flatnonzero(w.step_ok(fan))
    if not ok.size:
        raise Finished(False, "stuck: no free heading")
    return float(fan[ok[0]])


HALVINGS = 3  # a step is tried at 1/2, 1/4, 1/8 of its length before the plain rule
REGAIN = 4  # steps within which a lost wall is looked for


def obstacle_ahead(w: Walker) -> int:
    """Id of the obstacle that blocks a step towards the target (0 if none does)."""
    return int(w.probe(np.array([w.bearing()]))[1][0])


def follow_step(w: Walker, side: float, wall: int) -> tuple[float, float]:
    """Heading and length of the next step along obstacle ``wall`` (on the ``-side`` hand).

    A step that would meet another obstacle first (a gap narrower than the step) is
    halved instead, so the robot keeps to the obstacle it follows."""
    step = w.settings.step_m
    for _ in range(HALVINGS + 1):
        fan = w.fans(w.heading, -side)  # k turns towards the wall
        ok, met = w.probe(fan, step)
        if ok[0]:
            if ok.all():  # lost the wall (past a sharp corner): turn back towards it
                met = w.grid.cast(w.pos, fan, REGAIN * step)[1]
                back = np.flatnonzero(met == wall)
                return (float(fan[back[0]]) if back.size else w.heading), step
            k = int(np.argmin(ok))  # the first step that meets an obstacle
            if met[k] == wall:
                return float(fan[k - 1]), step  # last free before the wall
        else:
            away = np.roll(ok[::-1], 1)  # k turns away from the wall
            k = int(np.argmax(away))
            if away.any() and met[0] == wall and k * w.settings.turn_deg <= 90.0:
                return w.heading + side * math.radians(w.settings.turn_deg) * k, step
        step /= 2
    return first_free(w, w.heading, side), w.settings.step_m


def head_for_target(at_obstacle: Callable[[Walker], None]) -> Callable[[Walker], None]:
    """The drive of Bug1 and Bug2: straight at the target, ``at_obstacle`` at each hit point
    (it leaves the walker where the straight line may resume); a second hit at a hit point
    already used repeats the way round, a loop."""
    hits: list[Point] = []

    def drive(w: Walker) -> None:
        while True:
            if cast_to_target(w):
                continue
            if any(math.dist(w.pos, h) < 2 * w.settings.step_m for h in hits):
                raise Finished(False, "loop: hit the obstacle again at an old hit point")
            hits.append(w.pos)
            at_obstacle(w)

    return drive


def cast_to_target(w: Walker) -> bool:
    """Drive straight at the target until blocked; False if not even one step is free."""
    bearing = w.bearing()
    if not w.step_ok(np.array([bearing]))[0]:
        return False
    w.move_heading(bearing, w.run_length(bearing))
    return True


class HitReturn:
    """Where a boundary follower is with respect to its hit point, by winding.

    One circuit of an obstacle turns the heading through 360 degrees, a detour into a
    pocket and out again through about 0, so the robot has gone ``round`` once it has
    turned through more than three quarters of a full turn since leaving the hit point
    (``heading``: the heading it leaves with). It is ``near`` when it is also within two
    steps of the hit point, and has ``left`` it when it was near one move before and is
    more than two steps away now (it went by: any leave point within two steps of the hit
    point, as where an m-line clips a corner, lies behind it).

    RoboSim2D counts steps instead (at least ``max(10, 10 r / step)``, 25, before a return
    counts), and so did this code: the loop round an obstacle of less than 25 steps never
    closed (on the Nav2 depot map Bug1 circled a 0.2 m pillar until its loop detection
    failed it), and Bug2 gave up within two steps of a leave point it had not reached."""

    def __init__(self, hit: Point, heading: float, step_m: float) -> None:
        self.hit = hit
        self.heading = heading
        self.tol = 2 * step_m
        self.turned = 0.0  # heading change since the hit point, rad
        self.dist = math.inf  # distance to the hit point now
        self.last = math.inf  # and after the move before

    def moved(self, pos: Point, heading: float) -> None:
        """Record a move that ended at ``pos`` heading ``heading``."""
        self.turned += math.remainder(heading - self.heading, math.tau)
        self.heading = heading
        self.last, self.dist = self.dist, math.dist(pos, self.hit)

    @property
    def round(self) -> bool:
        return abs(self.turned) > 1.5 * math.pi

    @property
    def near(self) -> bool:
        return self.round and self.dist < self.tol

    @property
    def left(self) -> bool:
        return self.round and self.last < self.tol <= self.dist


class VisitMemory:
    """Positions driven through (every step), to tell a repeat of the same way apart.

    A revisit counts when the robot comes within ``tol_m`` of a point passed more than
    ``min_age`` records ago, heading the same way within 45 degrees (a crossing of an old
    track is not a repeat)."""

    def __init__(self, tol_m: float, min_age: int) -> None:
        self.tol = tol_m
        self.min_age = min_age
        self.cells: dict[tuple[int, int], list[tuple[int, float, float, float]]] = defaultdict(list)
        self.count = 0

    def _key(self, p: Point) -> tuple[int, int]:
        return math.floor(p[0] / self.tol), math.floor(p[1] / self.tol)

    def revisits(self, p: Point, heading: float) -> bool:
        kx, ky = self._key(p)
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                for n, x, y, h in self.cells.get((kx + dx, ky + dy), ()):
                    old = self.count - n > self.min_age
                    near = math.hypot(x - p[0], y - p[1]) < self.tol
                    if old and near and math.cos(h - heading) > math.cos(math.pi / 4):
                        return True
        return False

    def add(self, p: Point, heading: float) -> None:
        self.cells[self._key(p)].append((self.count, p[0], p[1], heading))
        self.count += 1

    def add_run(self, a: Point, b: Point, heading: float) -> bool:
        """Record the way ``a -> b`` every ``tol_m``; True if any of it is a revisit."""
        n = max(1, math.ceil(math.dist(a, b) / self.tol))
        seen = False
        for k in range(1, n + 1):
            p = (a[0] + (b[0] - a[0]) * k / n, a[1] + (b[1] - a[1]) * k / n)
            seen = seen or self.revisits(p, heading)
            self.add(p, heading)
        return seen
