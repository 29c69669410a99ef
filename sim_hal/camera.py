"""The sim camera: a :class:`hal.interfaces.Camera` that renders the world.

Frames are rendered at ``rate_hz`` of *simulated* time, stamped with the sim
clock at the instant they show, and published ``sim.camera_latency_s`` later (a real
camera's frame reaches the host after its exposure). Attached to a
:class:`~sim_hal.world.loop.SimLoop` (``loop.add_hook(camera.tick)``; done by
:meth:`SimCamera.from_spec` when a loop is given, which also hooks :meth:`begin` before
every other device so the world's render worker draws while they tick) it renders
inside the loop's step, so the image and its stamp always agree with the world.
Without a loop, :meth:`read` renders on demand and, on a free-running clock, advances
the clock to the next frame time.

Fault hooks: :meth:`freeze` -- ``"repeat"`` re-delivers the last image with fresh
stamps (a frozen sensor behind a live driver), ``"stop"`` delivers nothing,
``"black"`` delivers black frames that show nothing (a covered lens);
:meth:`set_rate` changes the frame rate (a camera dropping to 1 fps).
The last few renders (RGB, segmentation, depth, camera pose) are kept by
sequence number for the oracle.
"""

from __future__ import annotations

import math
import threading
import time
from collections import OrderedDict, deque
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from hal.devicestring import DeviceSpec, DeviceStringError
from hal.interfaces import Camera
from hal.types import ColorOrder, Frame
from sim_hal.clock import SimClock
from sim_hal.world.engine import CameraImage
from sim_hal.world.render_worker import DrawnRender
from sim_hal.world.world import World

FreezeMode = Literal["repeat", "stop", "black"]
KEEP_VIEWS = 8


@dataclass(frozen=True)
class RenderedView:
    """One render with the camera pose and optics that produced it."""

    image: CameraImage
    eye: tuple[float, float, float]
    yaw: float
    pitch: float  # radians, positive down
    hfov: float  # radians
    stamp: float
    seq: int


class SimCamera(Camera):
    """Renders ``world`` from the robot's camera, ``width`` x ``height``, ``hfov_deg`` wide."""

    def __init__(
        self,
        world: World,
        clock: SimClock,
        *,
        width: int | None = None,
        height: int | None = None,
        hfov_deg: float | None = None,
        rate_hz: float | None = None,
        name: str = "front",
        color_order: ColorOrder = ColorOrder.RGB,
    ) -> None:
        super().__init__()
        cfg = world.config
        self.world = world
        self.clock = clock
        self.name = name
        self.width = width or cfg.camera.width
        self.height = height or cfg.camera.height
        self.hfov_deg = hfov_deg or cfg.geometry.camera_hfov_deg
        self.rate_hz = rate_hz or cfg.sim.camera_rate_hz
        if self.width < 8 or self.height < 8 or not 0 < self.hfov_deg < 180 or self.rate_hz <= 0:
            raise ValueError(
                f"sim camera {name!r}: bad optics {self.width}x{self.height}, "
                f"hfov {self.hfov_deg}, rate {self.rate_hz}"
            )
        self.color_order = color_order
        self.period = 1.0 / self.rate_hz
        self.latency_s = world.config.sim.camera_latency_s
        self._next_due = clock.now()
        self._seq = 0
        self._delivered = 0
        self._latest: Frame | None = None
        self._views: OrderedDict[int, RenderedView] = OrderedDict()
        #: Frames taken and not yet published: (stamp, render and pose, or None to repeat).
        self._pending: deque[tuple[float, Any]] = deque()
        self._frozen: FreezeMode | None = None
        self._ticking = False
        self._closed = False
        self._cond = threading.Condition()
        # Warm-up: the first EGL render at a size sets up its framebuffer (about 0.5 s
        # on llvmpipe); do it now rather than inside the first loop step. (Which thread
        # renders no longer matters: the world's Engine runs every render on its GL thread.)
        world.render(self.width, self.height, self.hfov_deg)

    @classmethod
    def from_spec(cls, spec: DeviceSpec, **context: Any) -> SimCamera:
        """``sim:NAME[?width=W&height=H&fov=DEG&rate=HZ]``; needs ``world`` (and ``clock``)."""
        world = context.get("world")
        if not isinstance(world, World):
            raise DeviceStringError(
                f"{spec.text!r}: the sim camera renders a World; build it with "
                "build_device('camera', text, world=world, clock=clock[, loop=loop])"
            )
        clock = context.get("clock")
        if not isinstance(clock, SimClock):
            clock = SimClock()
        fov = spec.option("fov")
        rate = spec.option("rate")
        try:
            hfov = float(fov) if fov is not None else None
            hz = float(rate) if rate is not None else None
        except ValueError:
            raise DeviceStringError(f"{spec.text!r}: fov and rate must be numbers") from None
        camera = cls(
            world,
            clock,
            width=spec.int_option("width", world.config.camera.width),
            height=spec.int_option("height", world.config.camera.height),
            hfov_deg=hfov,
            rate_hz=hz,
            name=str(spec.args.get("name", "front")),
            color_order=ColorOrder(world.config.camera.color_order),
        )
        loop = context.get("loop")
        if loop is not None:
            loop.add_hook(camera.begin, first=True)
            loop.add_hook(camera.tick)
        return camera

    # -- producing frames -------------------------------------------------------------

    def begin(self, t: float) -> None:
        """Loop hook run before the other devices': start the render due at ``t``, so a
        render worker draws it while they tick (see :meth:`tick`)."""
        self._ticking = True
        self._start(t)

    def tick(self, t: float) -> None:
        """Loop hook: render (or, frozen, repeat) a frame when one is due at time ``t``, and
        publish each frame whose ``sim.camera_latency_s`` is over, stamped when it was taken."""
        self._ticking = True
        self._start(t)
        self._deliver(t)

    def _start(self, t: float) -> None:
        if t + 1e-9 < self._next_due or self._closed:
            return
        self._next_due = max(self._next_due + self.period, t)
        if self._frozen == "stop":
            return
        if self._frozen == "repeat" and self._latest is not None:
            self._pending.append((t, None))
        elif self._frozen == "black":
            self._pending.append((t, self._black_view()))
        else:
            pending, eye, yaw = self.world.render_robot_view(self.width, self.height, self.hfov_deg)
            self._pending.append((t, (pending, eye, yaw)))

    def _deliver(self, t: float) -> None:
        while self._pending and self._pending[0][0] + self.latency_s <= t + 1e-9:
            stamp, what = self._pending.popleft()
            if what is None:  # frozen: the last image again, freshly stamped
                if self._latest is not None:
                    self._publish(self._latest.image, stamp, None)
                continue
            view, eye, yaw = what
            self._publish_view(view.result(), eye, yaw, stamp)

    def capture(self, t: float | None = None) -> Frame:
        """Render now (stamped ``t``, default the clock's time) and make it the newest frame."""
        stamp = self.clock.now() if t is None else t
        pending, eye, yaw = self.world.render_robot_view(self.width, self.height, self.hfov_deg)
        return self._publish_view(pending.result(), eye, yaw, stamp)

    def _publish_view(
        self, image: CameraImage, eye: tuple[float, float, float], yaw: float, stamp: float
    ) -> Frame:
        pitch = math.radians(self.world.config.geometry.camera_pitch_deg)
        rgb = image.rgb if self.color_order is ColorOrder.RGB else image.rgb[:, :, ::-1].copy()
        view = (image, eye, yaw, pitch, math.radians(self.hfov_deg))
        return self._publish(rgb, stamp, view)

    def _black_view(self) -> tuple[DrawnRender, tuple[float, float, float], float]:
        """A render that saw nothing: no body hit, every pixel at the far plane."""
        eye, _look = self.world.camera_pose()
        shape = (self.height, self.width)
        image = CameraImage(
            np.zeros((*shape, 3), np.uint8),
            np.full(shape, -1, np.int32),
            np.full(shape, self.world.config.sim.far_clip_m, np.float32),
        )
        return DrawnRender(image), eye, self.world.robot_pose().yaw

    def _publish(self, rgb: Any, stamp: float, view: tuple | None) -> Frame:
        with self._cond:
            self._seq += 1
            frame = Frame(rgb, stamp, self.color_order, self._seq)
            if view is not None:
                self._views[self._seq] = RenderedView(*view, stamp=stamp, seq=self._seq)
                while len(self._views) > KEEP_VIEWS:
                    self._views.popitem(last=False)
            elif self._latest is not None and self._latest.seq in self._views:
                self._views[self._seq] = self._views[self._latest.seq]  # repeated view
            self._latest = frame
            self.health.count("frames")
            self._cond.notify_all()
            return frame

    # -- hal.Camera ---------------------------------------------------------------

    def read(self, timeout: float = 1.0) -> Frame | None:
        """Newest frame not returned before, waiting up to ``timeout`` wall seconds (0: poll)."""
        if not self._ticking and not self._closed:
            self._on_demand()
        deadline = time.monotonic() + max(0.0, timeout)
        with self._cond:
            while not self._closed:
                frame = self._latest
                if frame is not None and frame.seq > self._delivered:
                    self._delivered = frame.seq
                    return frame
                left = deadline - time.monotonic()
                if left <= 0:
                    if timeout > 0:  # a poll (timeout 0, the lockstep driver) is no timeout
                        self.health.count("read_timeouts")
                    return None
                self._cond.wait(left)
        return None

    def _on_demand(self) -> None:
        """No loop drives the camera: render when a frame is due and publish it when its
        latency is over, moving a free clock to each."""
        free = not self.clock.driven
        now = self.clock.now()
        if not self._pending:
            if now + 1e-9 < self._next_due and free:
                self.clock.wait_until(self._next_due)
                now = self.clock.now()
            self._start(now)
        if self._pending and free:
            self.clock.wait_until(max(now, self._pending[0][0] + self.latency_s))
            now = self.clock.now()
        self._deliver(now)

    def view(self, seq: int) -> RenderedView | None:
        """The render behind frame ``seq`` while it is among the last few."""
        with self._cond:
            return self._views.get(seq)

    def freeze(self, mode: FreezeMode | None = "repeat") -> None:
        """Fault hook: ``repeat`` the last image, ``stop`` delivering, deliver ``black``
        frames, or None to recover."""
        if mode not in ("repeat", "stop", "black", None):
            raise ValueError(f"freeze mode must be 'repeat', 'stop', 'black' or None, got {mode!r}")
        self._frozen = mode
        self.health.count(f"freeze_{mode or 'off'}")

    def set_rate(self, rate_hz: float) -> None:
        """Fault hook: render ``rate_hz`` frames per simulated second from the next one on."""
        if not rate_hz > 0:
            raise ValueError(f"camera rate must be > 0, got {rate_hz}")
        self.rate_hz = rate_hz
        self.period = 1.0 / rate_hz
        self.health.count("rate_changed")

    @property
    def frozen(self) -> FreezeMode | None:
        return self._frozen

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify_all()
