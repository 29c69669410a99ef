"""The robot's body: a kinematic cylinder moved by body velocity, stopped by what it hits.

Kinematic rather than dynamic: the ESC model already decides the wheel speeds,
so the world only has to integrate them and refuse motion into obstacles. Each
step is cut into sub-steps no longer than a quarter of the radius (a swept test:
nothing thinner than that can be tunnelled through at any speed); a sub-step that
would penetrate an obstacle is shortened by bisection to end at the obstacle, and
the rest of it slides along the contact's tangent when that is free, else stops.
Every blocked step is recorded as a :class:`Contact`.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Any

from hal.types import wrap_angle
from sim_hal.world.scene import Scene

PENETRATION_TOLERANCE_M = 1e-3
BISECT_STEPS = 6  # a blocked sub-step (<= radius/4) ends within 1/64 of it of the obstacle
ROBOT_GROUP = 1 << 4  # collision filter group of the robot (Bullet's static bodies are group 2)
RAY_MASK = 0xFFFF & ~ROBOT_GROUP  # ray casts hit everything but the robot
ALL_MASK = 0xFFFF


@dataclass(frozen=True)
class Contact:
    """The robot touched ``kind``/``name`` at simulated time ``t`` at robot position (x, y)."""

    t: float
    x: float
    y: float
    kind: str
    name: str
    normal: tuple[float, float]  # unit, from the obstacle towards the robot


@dataclass(frozen=True)
class Motion:
    """What one step did: the pose reached and whether something blocked it."""

    x: float
    y: float
    yaw: float
    blocked: bool


class RobotBody:
    """The cylinder in PyBullet plus its planar pose and the contact log."""

    def __init__(self, scene: Scene, radius: float, height: float, max_contacts: int) -> None:
        self.scene = scene
        self.p: Any = scene.p
        self.radius = radius
        self.height = height
        col = self.p.createCollisionShape(
            self.p.GEOM_CYLINDER, radius=radius, height=height, physicsClientId=scene.cid
        )
        # No visual shape is given; PyBullet would draw the collision shape, so the
        # camera sits ahead of the cylinder (sim.camera_forward_m) and never sees it.
        self.id = self.p.createMultiBody(
            baseMass=0,
            baseCollisionShapeIndex=col,
            basePosition=(0.0, 0.0, height / 2),
            physicsClientId=scene.cid,
        )
        self.p.setCollisionFilterGroupMask(
            self.id, -1, ROBOT_GROUP, ALL_MASK, physicsClientId=scene.cid
        )
        self.x = 0.0
        self.y = 0.0
        self.yaw = 0.0
        self.contacts: deque[Contact] = deque(maxlen=max_contacts)
        self.contact_count = 0

    def place_body(self, x: float, y: float) -> None:
        """Put the body at (x, y), the robot's pose unchanged (probes, and the render
        worker's copy of the body following the parent's robot)."""
        self.p.resetBasePositionAndOrientation(
            self.id, (x, y, self.height / 2), (0.0, 0.0, 0.0, 1.0), physicsClientId=self.scene.cid
        )

    def penetration(self, x: float, y: float) -> tuple[int, tuple[float, float]] | None:
        """The deepest obstacle the cylinder at (x, y) penetrates: (body id, unit normal)."""
        self.place_body(x, y)
        r = self.radius
        lo, hi = (x - r, y - r, 0.0), (x + r, y + r, self.height)
        near = self.p.getOverlappingObjects(lo, hi, physicsClientId=self.scene.cid) or []
        worst: tuple[float, int, tuple[float, float]] | None = None
        for body_id, _link in near:
            if body_id == self.id or self.scene.kind_of(body_id) in (None, "floor"):
                continue
            points = self.p.getClosestPoints(self.id, body_id, 0.0, physicsClientId=self.scene.cid)
            for pt in points or ():
                depth = pt[8]
                if depth < -PENETRATION_TOLERANCE_M and (worst is None or depth < worst[0]):
                    nx, ny = pt[7][0], pt[7][1]
                    norm = math.hypot(nx, ny)
                    normal = (nx / norm, ny / norm) if norm > 1e-9 else (0.0, 0.0)
                    worst = (depth, body_id, normal)
        self.place_body(self.x, self.y)
        return None if worst is None else (worst[1], worst[2])

    def set_pose(self, x: float, y: float, yaw: float) -> None:
        """Teleport; :class:`ValueError` when the pose overlaps an obstacle."""
        hit = self.penetration(x, y)
        if hit is not None:
            body = self.scene.bodies[hit[0]]
            raise ValueError(
                f"robot pose ({x:.2f}, {y:.2f}) overlaps {body.kind} {body.name!r}; "
                f"pick a free spot (radius {self.radius} m)"
            )
        self.x, self.y, self.yaw = x, y, wrap_angle(yaw)
        self.place_body(x, y)

    def move(self, t: float, dx: float, dy: float, dyaw: float) -> Motion:
        """Move by a world-frame displacement, turning by ``dyaw`` (a cylinder turns freely)."""
        self.yaw = wrap_angle(self.yaw + dyaw)
        dist = math.hypot(dx, dy)
        blocked = False
        if dist > 0.0:
            n = max(1, math.ceil(dist / (0.25 * self.radius)))
            sx, sy = dx / n, dy / n
            for _ in range(n):
                hit = self.penetration(self.x + sx, self.y + sy)
                if hit is None:
                    self.x += sx
                    self.y += sy
                    continue
                blocked = True
                free = self._approach(sx, sy)  # close the gap to the obstacle
                self.x += free * sx
                self.y += free * sy
                self._record(t, hit)
                nx, ny = hit[1]
                rx, ry = (1.0 - free) * sx, (1.0 - free) * sy
                into = rx * nx + ry * ny
                if into < 0.0:  # slide: the rest of the step less its part into the obstacle
                    tx, ty = rx - into * nx, ry - into * ny
                    if (
                        math.hypot(tx, ty) > 1e-9
                        and self.penetration(self.x + tx, self.y + ty) is None
                    ):
                        self.x += tx
                        self.y += ty
                        along = sx * nx + sy * ny
                        sx, sy = sx - along * nx, sy - along * ny
                        continue
                break
        self.place_body(self.x, self.y)
        return Motion(self.x, self.y, self.yaw, blocked)

    def _approach(self, sx: float, sy: float) -> float:
        """Largest free fraction of the sub-step (sx, sy), by bisection to 1/64 of it."""
        lo, hi = 0.0, 1.0
        for _ in range(BISECT_STEPS):
            mid = 0.5 * (lo + hi)
            if self.penetration(self.x + mid * sx, self.y + mid * sy) is None:
                lo = mid
            else:
                hi = mid
        return lo

    def _record(self, t: float, hit: tuple[int, tuple[float, float]]) -> None:
        body = self.scene.bodies[hit[0]]
        last = self.contacts[-1] if self.contacts else None
        if last is not None and last.t == t and last.name == body.name:
            return  # one entry per obstacle and step
        self.contact_count += 1
        self.contacts.append(Contact(t, self.x, self.y, body.kind, body.name, hit[1]))
