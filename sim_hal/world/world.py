"""The simulated world: a ROS map extruded into PyBullet, a robot that moves in it,
the target and props, ray casts for the LiDAR and renders for the camera.

Everything the sim devices need reads from here, under one lock (PyBullet's
client is not thread-safe): pose and heading for the FC, ray casts for the
LiDAR, renders for the camera, and motion from body velocity or wheel speeds
from the ESC model. The world owns no clock: :meth:`step` advances
:attr:`time` and the simulation loop keeps a :class:`~sim_hal.clock.SimClock`
in step with it.
"""

from __future__ import annotations

import logging
import math
import threading
from collections.abc import Sequence
from pathlib import Path
from types import TracebackType
from typing import Self

import numpy as np

from hal.kinematics import Drive
from hal.types import Attitude, ImuSample, Pose
from sim_hal.settings import SimSettings
from sim_hal.world.culling import WallCuller
from sim_hal.world.engine import Backend, CameraImage, Engine
from sim_hal.world.occupancy import OccupancyMap, downsample_factor, load_map
from sim_hal.world.places import COMPUTED, FreeSpace, Place, load_places, with_default_places
from sim_hal.world.rays import cast_level
from sim_hal.world.render_worker import (
    DrawnRender,
    PendingRender,
    RenderRequest,
    RenderWorker,
    RenderWorkerError,
    WorkerRender,
)
from sim_hal.world.robot import RAY_MASK, Contact, Motion, RobotBody
from sim_hal.world.scene import KINDS, PROP_SIZES, Body, Scene

log = logging.getLogger(__name__)

GRAVITY = 9.80665
PLACEMENT_MARGIN_M = 0.1


class World:
    """A map-built world with one robot; see docs/sim.md for the public API."""

    def __init__(
        self,
        occupancy: OccupancyMap,
        config: SimSettings | None = None,
        *,
        places: dict[str, Place] | None = None,
        backend: Backend | None = None,
        default_places: bool = False,
    ) -> None:
        self.config = config or SimSettings()
        sim = self.config.sim
        self.occupancy = occupancy
        grid = occupancy.downsampled(downsample_factor(occupancy.resolution, sim.wall_cell_m))
        blocked = np.pad(grid.blocked(sim.unknown_cells), 1, constant_values=True)
        lx, ly = grid.local_to_world(-grid.resolution, -grid.resolution)
        #: The wall grid as built: merged cells plus a one-cell wall around the map.
        self.grid = OccupancyMap(
            np.where(blocked, 1, 0).astype(np.int8),
            grid.resolution,
            (float(lx), float(ly), grid.origin[2]),
            occupancy.source,
        )
        self.free_space = FreeSpace(self.grid, blocked)
        self.places: dict[str, Place] = dict(places or {})
        if default_places:  # a map's start and target even where it names none
            clearance = self.config.geometry.robot_radius_m + PLACEMENT_MARGIN_M
            self.places = with_default_places(self.free_space, self.places, clearance)
        self.rng = np.random.default_rng(sim.seed)
        self.drive = Drive(self.config.geometry)  # built once: its pseudo-inverse costs an SVD
        self._lock = threading.RLock()
        self.engine = Engine(backend or sim.render_backend)
        self._culler: WallCuller | None = None
        self._worker: RenderWorker | None = None
        self._worker_off = not sim.render_worker  # also once a worker has failed
        try:
            # Bodies with visual shapes are made on the GL thread (see Engine).
            self.scene = Scene(self.engine)
            rects = self.engine.on_gl(self.scene.add_map, grid, blocked, sim.wall_height_m)
            self.wall_boxes = len(rects)
            geometry = self.config.geometry
            self.robot = self.engine.on_gl(
                RobotBody, self.scene, geometry.robot_radius_m, sim.robot_height_m, sim.max_contacts
            )
        except BaseException:
            self.engine.close()
            raise
        self.time = 0.0
        self.distance = 0.0
        self.target: Body | None = None
        self._velocity_world = (0.0, 0.0)
        self._accel_world = (0.0, 0.0)
        self._yaw_rate = 0.0
        self._closed = False
        start = self.places.get("start")
        if start is not None:
            self.set_robot_pose(start.x, start.y, start.yaw or 0.0)
        else:
            x, y = self.free_space.clearest()
            self.set_robot_pose(x, y, 0.0)

    # -- construction ---------------------------------------------------------------

    @classmethod
    def from_map(
        cls, path: str | Path, config: SimSettings | None = None, *, backend: Backend | None = None
    ) -> World:
        """A world from a map_server YAML, with the places of ``<stem>.places.yaml`` beside it
        and ``start`` and ``target`` computed where that file (or the file) lacks them."""
        places = load_places(path)
        return cls(load_map(path), config, places=places, backend=backend, default_places=True)

    @classmethod
    def open_floor(
        cls,
        size_m: tuple[float, float] = (12.0, 12.0),
        config: SimSettings | None = None,
        *,
        backend: Backend | None = None,
    ) -> World:
        """A walled empty room centred on the origin (for tests and the docs' views)."""
        res = 0.05
        cells = (round(size_m[1] / res), round(size_m[0] / res))
        grid = np.zeros(cells, dtype=np.int8)
        occ = OccupancyMap(grid, res, (-size_m[0] / 2, -size_m[1] / 2, 0.0), "open-floor")
        return cls(occ, config, backend=backend)

    @property
    def backend(self) -> str:
        return self.engine.backend

    def close(self) -> None:
        """Release PyBullet and the mesh files; idempotent."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            if self._worker is not None:
                self._worker.close()
            self.engine.close()
            self.scene.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    # -- places, target and props ----------------------------------------------------

    def resolve(self, where: str | Sequence[float]) -> Place:
        """A place by name (the map's places file, or clearest/farthest/random) or (x, y[, yaw])."""
        if isinstance(where, str):
            if where in self.places:
                return self.places[where]
            if where not in COMPUTED:
                known = sorted({*self.places, *COMPUTED})
                raise KeyError(f"unknown place {where!r}; known: {', '.join(known)}")
            clearance = self.robot.radius + PLACEMENT_MARGIN_M
            with self._lock:
                if where == "clearest":
                    x, y = self.free_space.clearest()
                elif where == "farthest":
                    x, y = self.free_space.farthest(self.robot.x, self.robot.y, clearance)
                else:
                    x, y = self.free_space.random(self.rng, self.robot.x, self.robot.y, clearance)
            return Place(where, x, y)
        values = [float(v) for v in where]
        if len(values) not in (2, 3):
            raise ValueError(f"a place is (x, y) or (x, y, yaw), got {where!r}")
        return Place("xy", values[0], values[1], values[2] if len(values) == 3 else None)

    def _check_spot(self, x: float, y: float, radius: float, what: str) -> None:
        clearance = self.free_space.clearance_at(x, y)
        if clearance < radius:
            raise ValueError(
                f"{what} at ({x:.2f}, {y:.2f}) needs {radius:.2f} m clear of walls, "
                f"has {clearance:.2f} m"
            )
        if math.hypot(x - self.robot.x, y - self.robot.y) < radius + self.robot.radius:
            raise ValueError(f"{what} at ({x:.2f}, {y:.2f}) would stand on the robot")

    def place_target(
        self, where: str | Sequence[float] = "target", yaw: float | None = None
    ) -> Body:
        """Put the (single) teddy bear at a named place or (x, y); it faces ``yaw`` or the robot."""
        place = self.resolve(where)
        with self._lock:
            if self.target is not None:
                self.engine.on_gl(self.scene.remove, self.target.id)
                self.target = None
            facing = yaw if yaw is not None else place.yaw
            if facing is None:
                facing = math.atan2(self.robot.y - place.y, self.robot.x - place.x)
            self._check_spot(place.x, place.y, 0.2, "target")
            self.target = self.engine.on_gl(self.scene.add_target, place.x, place.y, facing)
            return self.target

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
        """A ``box`` or ``shelf`` standing at (x, y); it may touch walls but not the robot."""
        with self._lock:
            lx, ly, _ = size or PROP_SIZES.get(kind, (0.0, 0.0, 0.0))
            if math.hypot(x - self.robot.x, y - self.robot.y) < self.robot.radius + min(lx, ly) / 2:
                raise ValueError(f"{kind} at ({x:.2f}, {y:.2f}) would stand on the robot")
            return self.engine.on_gl(self.scene.add_prop, kind, x, y, yaw, size=size, name=name)

    def scatter_props(
        self,
        count: int,
        around: tuple[float, float],
        radius: float,
        kinds: Sequence[str] = ("box", "box", "shelf"),
        keep_clear: float | None = None,
    ) -> list[Body]:
        """``count`` props at seeded random free spots within ``radius`` of ``around``.

        Spots keep ``keep_clear`` (default: one robot diameter) from the robot and the
        target so the clutter never traps them outright.
        """
        clear = keep_clear if keep_clear is not None else 2 * self.robot.radius
        out: list[Body] = []
        with self._lock:
            for _attempt in range(50 * max(count, 1)):
                if len(out) == count:
                    break
                kind = str(kinds[int(self.rng.integers(len(kinds)))])
                lx, ly, _ = PROP_SIZES[kind]
                ang = self.rng.uniform(-math.pi, math.pi)
                dist = radius * math.sqrt(self.rng.uniform())
                x, y = around[0] + dist * math.cos(ang), around[1] + dist * math.sin(ang)
                r = math.hypot(lx, ly) / 2
                if self.free_space.clearance_at(x, y) < r:
                    continue
                keep = [(self.robot.x, self.robot.y, self.robot.radius)]
                if self.target is not None:
                    keep.append((self.target.x, self.target.y, self.target.radius))
                keep += [(b.x, b.y, b.radius) for b in self.scene.bodies.values() if b.radius > 0]
                if any(math.hypot(x - kx, y - ky) < r + kr + clear for kx, ky, kr in keep):
                    continue
                yaw = float(self.rng.uniform(-math.pi, math.pi))
                out.append(self.engine.on_gl(self.scene.add_prop, kind, x, y, yaw))
        return out

    # -- the robot -----------------------------------------------------------------------

    def set_robot_pose(self, x: float, y: float, yaw: float = 0.0) -> None:
        """Teleport the robot; :class:`ValueError` if it would overlap a wall or prop."""
        with self._lock:
            self.robot.set_pose(x, y, yaw)
            self._velocity_world = (0.0, 0.0)
            self._accel_world = (0.0, 0.0)
            self._yaw_rate = 0.0

    def robot_pose(self) -> Pose:
        """True pose; ``vx``/``vy`` in the body frame (x forward, y left), as odometry reports."""
        with self._lock:
            vx, vy = self._body_frame(*self._velocity_world)
            return Pose(
                x=self.robot.x,
                y=self.robot.y,
                yaw=self.robot.yaw,
                vx=vx,
                vy=vy,
                yaw_rate=self._yaw_rate,
                distance=self.distance,
                stamp=self.time,
            )

    def _body_frame(self, wx: float, wy: float) -> tuple[float, float]:
        c, s = math.cos(self.robot.yaw), math.sin(self.robot.yaw)
        return c * wx + s * wy, -s * wx + c * wy

    def step(self, dt: float, vx: float = 0.0, vy: float = 0.0, yaw_rate: float = 0.0) -> Motion:
        """Advance ``dt`` s with a body-frame velocity; walls and props stop the robot."""
        if not dt > 0 or not math.isfinite(dt):
            raise ValueError(f"step dt must be > 0, got {dt}")
        for name, v in (("vx", vx), ("vy", vy), ("yaw_rate", yaw_rate)):
            if not math.isfinite(v):
                raise ValueError(f"step {name} must be finite, got {v}")
        with self._lock:
            x0, y0 = self.robot.x, self.robot.y
            mid = self.robot.yaw + 0.5 * yaw_rate * dt  # midpoint heading for the arc
            c, s = math.cos(mid), math.sin(mid)
            dx, dy = (c * vx - s * vy) * dt, (s * vx + c * vy) * dt
            self.time += dt
            motion = self.robot.move(self.time, dx, dy, yaw_rate * dt)
            moved = (self.robot.x - x0, self.robot.y - y0)
            self.distance += math.hypot(*moved)
            v_new = (moved[0] / dt, moved[1] / dt)
            self._accel_world = (
                (v_new[0] - self._velocity_world[0]) / dt,
                (v_new[1] - self._velocity_world[1]) / dt,
            )
            self._velocity_world = v_new
            self._yaw_rate = yaw_rate
            return motion

    def step_wheels(self, dt: float, rim_speeds: Sequence[float]) -> Motion:
        """Advance with four wheel rim speeds (m/s, WHEEL_NAMES order) through the drive's
        kinematics, so a differential base cannot slide sideways."""
        rims = np.asarray(rim_speeds, dtype=float)
        if rims.shape != (4,) or not np.all(np.isfinite(rims)):
            raise ValueError(f"need four finite rim speeds, got {rim_speeds!r}")
        vx, vy, wz = self.drive.kinematics.to_body(rims)
        return self.step(dt, vx, vy, wz)

    def step_motor_rpm(self, dt: float, rpm: Sequence[float]) -> Motion:
        """Advance with four motor rpm, rover-forward sign (``sim_hal.esc`` ``rover_motor_rpm``)."""
        rims = self.drive.motor_rpm_to_rim(np.asarray(rpm, dtype=float))
        return self.step_wheels(dt, rims)

    @property
    def contacts(self) -> list[Contact]:
        """Recorded contacts, oldest first (at most ``sim.max_contacts``)."""
        with self._lock:
            return list(self.robot.contacts)

    @property
    def contact_count(self) -> int:
        return self.robot.contact_count

    # -- what the sensors see --------------------------------------------------------------

    def heading_sample(
        self,
    ) -> tuple[float, float, tuple[float, float, float], tuple[float, float, float]]:
        """``(yaw, yaw_rate, accel, gyro)``, body frame FLU: the sim FC's heading source."""
        with self._lock:
            ax, ay = self._body_frame(*self._accel_world)
            return (
                self.robot.yaw,
                self._yaw_rate,
                (ax, ay, GRAVITY),
                (0.0, 0.0, self._yaw_rate),
            )

    def attitude(self) -> Attitude:
        yaw, rate, _, _ = self.heading_sample()
        return Attitude(0.0, 0.0, yaw, rate, self.time)

    def imu(self) -> ImuSample:
        _, _, accel, gyro = self.heading_sample()
        return ImuSample(accel, gyro, self.time)

    def raycast(
        self,
        angles: np.ndarray | Sequence[float],
        max_range: float | None = None,
        min_range: float | None = None,
    ) -> np.ndarray:
        """Ranges (m) from the LiDAR at the given angles (rad, CCW from its forward axis).

        The LiDAR sits at the robot centre, ``sim.lidar_height_m`` up, turned by
        ``lidar.mount_yaw_deg``. No return within [min_range, max_range] -> ``nan``.
        The robot's own body is not hit.
        """
        lidar = self.config.lidar
        far = lidar.max_range_m if max_range is None else max_range
        near = lidar.min_range_m if min_range is None else min_range
        a = np.asarray(angles, dtype=float).ravel()
        if a.size == 0:
            return np.full(np.shape(angles), np.nan)
        with self._lock:
            h = self.config.sim.lidar_height_m
            heading = self.robot.yaw + math.radians(lidar.mount_yaw_deg) + a
            directions = np.stack([np.cos(heading), np.sin(heading)], axis=1)
            origin = (self.robot.x, self.robot.y, h)
            reach = np.full(a.size, far)
            _, out = cast_level(self.engine, origin, directions, reach, mask=RAY_MASK)
        out[(out < near) | (out > far)] = np.nan
        return out.reshape(np.shape(angles))

    def camera_pose(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """Eye and look-at point of the robot's camera (forward offset, height, pitch)."""
        g, sim = self.config.geometry, self.config.sim
        with self._lock:
            yaw = self.robot.yaw
            c, s = math.cos(yaw), math.sin(yaw)
            eye = (
                self.robot.x + c * sim.camera_forward_m,
                self.robot.y + s * sim.camera_forward_m,
                g.camera_height_m,
            )
        pitch = math.radians(g.camera_pitch_deg)
        look = (
            eye[0] + c * math.cos(pitch),
            eye[1] + s * math.cos(pitch),
            eye[2] - math.sin(pitch),
        )
        return eye, look

    def render(
        self,
        width: int | None = None,
        height: int | None = None,
        hfov_deg: float | None = None,
        *,
        eye: tuple[float, float, float] | None = None,
        look_at: tuple[float, float, float] | None = None,
    ) -> CameraImage:
        """RGB, segmentation (body ids) and depth from the robot's camera (or ``eye``)."""
        return self.render_async(width, height, hfov_deg, eye=eye, look_at=look_at).result()

    def render_async(
        self,
        width: int | None = None,
        height: int | None = None,
        hfov_deg: float | None = None,
        *,
        eye: tuple[float, float, float] | None = None,
        look_at: tuple[float, float, float] | None = None,
    ) -> PendingRender:
        """:meth:`render` of the world as it is now, drawn by the render worker while the
        caller goes on (``sim.render_worker``), or in process before this returns."""
        cam = self.config.camera
        w = width or cam.width
        h = height or cam.height
        if w < 8 or h < 8:
            raise ValueError(f"render size {w}x{h} too small")
        hfov = math.radians(hfov_deg or self.config.geometry.camera_hfov_deg)
        vfov = math.degrees(2.0 * math.atan(math.tan(hfov / 2.0) * h / w))
        with self._lock:
            if eye is None or look_at is None:
                eye, look_at = self.camera_pose()
            request = RenderRequest(w, h, eye, look_at, hfov, vfov, (self.robot.x, self.robot.y))
            worker = self._render_worker()
            if worker is not None:
                try:
                    return WorkerRender(worker, worker.submit(request), request, self._draw_instead)
                except RenderWorkerError as exc:
                    self._worker_failed(exc)
            return DrawnRender(self._draw_here(request))

    def _draw_instead(self, request: RenderRequest, exc: RenderWorkerError) -> CameraImage:
        """A render the worker failed: drawn here, and every render after it."""
        with self._lock:
            self._worker_failed(exc)
            return self._draw_here(request)

    def _draw_here(self, request: RenderRequest) -> CameraImage:
        """Draw in this process (on the GL thread)."""
        with self._lock:
            return self.engine.on_gl(self._draw, request)

    def _draw(self, request: RenderRequest) -> CameraImage:
        """Draw ``request`` on the thread that owns the client (the GL thread, or the
        worker's only thread), hiding the wall chunks it cannot see where the culler applies."""
        w, h, eye, look = request.width, request.height, request.eye, request.look_at
        culler = self._wall_culler()
        if culler is None:
            return self._render(w, h, eye, look, request.vfov_deg)
        if culler.applies(eye, look):
            yaw = math.atan2(look[1] - eye[1], look[0] - eye[0])
            culler.show(culler.visible(eye, yaw, request.hfov, w))
        else:
            culler.show_all()
        image = self._render(w, h, eye, look, request.vfov_deg)
        return CameraImage(image.rgb, culler.segment_ids(image.seg), image.depth)

    def _render(
        self,
        w: int,
        h: int,
        eye: tuple[float, float, float],
        look_at: tuple[float, float, float],
        vfov: float,
    ) -> CameraImage:
        sim = self.config.sim
        return self.engine.render(
            w, h, eye, look_at, vfov_deg=vfov, near=sim.near_clip_m, far=sim.far_clip_m
        )

    def _render_worker(self) -> RenderWorker | None:
        """The worker of the scene as it is, forked at the first render after a body was
        added or removed (so the parent never builds the culler's chunks); None where
        renders are drawn in process (off, EGL, or a worker failed before)."""
        if self._worker_off or self.backend != "tiny":
            return None
        version = self.scene.version
        if self._worker is not None and self._worker.version != version:
            self._worker.retire()
            self._worker = None
        if self._worker is None:
            worker = RenderWorker(version)
            try:
                self.engine.on_gl(worker.fork, self._draw_in_worker)
            except (OSError, ValueError, RenderWorkerError) as exc:
                self._worker_failed(exc)
                return None
            self._worker = worker
        return self._worker

    def _draw_in_worker(self, request: RenderRequest) -> CameraImage:
        """:meth:`_draw` in the forked child, whose copy of the robot's body is moved to
        where the parent's stands. Nothing else runs there, so no lock is taken (a parent
        thread may have held the world's at the fork)."""
        self.robot.place_body(*request.robot_xy)
        return self._draw(request)

    def _worker_failed(self, exc: BaseException) -> None:
        log.warning("render worker unavailable (%s); drawing in process", exc)
        self._worker_off = True
        if self._worker is not None:
            self._worker.close()
            self._worker = None

    def _wall_culler(self) -> WallCuller | None:
        """The culler of TinyRenderer's walls on a map of at least ``sim.cull_min_wall_boxes``
        wall boxes, made at the first render so that every body made before it keeps its
        id (the oracle's place keys read segment ids)."""
        sim = self.config.sim
        walls = self.scene.walls
        wanted = sim.wall_chunk_m > 0 and self.backend == "tiny" and walls is not None
        if self._culler is None and wanted and self.wall_boxes >= sim.cull_min_wall_boxes:
            self._culler = self.engine.on_gl(WallCuller, self.scene, walls, sim.wall_chunk_m)
        return self._culler

    def render_robot_view(
        self, width: int, height: int, hfov_deg: float
    ) -> tuple[PendingRender, tuple[float, float, float], float]:
        """A render from the robot's camera (see :meth:`render_async`) with the eye and
        heading it is taken from."""
        with self._lock:
            eye, look = self.camera_pose()
            pending = self.render_async(width, height, hfov_deg, eye=eye, look_at=look)
            return pending, eye, self.robot.yaw

    def kind_image(self, seg: np.ndarray) -> dict[str, np.ndarray]:
        """Boolean mask per body kind (floor, wall, box, shelf, target) of a segmentation."""
        with self._lock:
            index = self.scene.kind_index(seg)
        return {kind: index == i for i, kind in enumerate(KINDS)}

    def kind_mask(self, seg: np.ndarray, kind: str) -> np.ndarray:
        """Where segment ids ``seg`` (any shape) are bodies of ``kind``."""
        with self._lock:
            return self.scene.kind_index(seg) == KINDS.index(kind)

    def target_range(self) -> float | None:
        """Distance from the robot centre to the target centre, or None without a target."""
        with self._lock:
            if self.target is None:
                return None
            return math.hypot(self.target.x - self.robot.x, self.target.y - self.robot.y)


__all__ = ["World"]
