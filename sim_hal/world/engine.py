"""One PyBullet physics client in DIRECT mode and the renderer behind its camera.

``egl`` loads PyBullet's EGL plugin (hardware OpenGL path, on Mesa llvmpipe
where there is no GPU); ``tiny`` is PyBullet's built-in software TinyRenderer;
``auto`` tries EGL and falls back to TinyRenderer when the plugin does not load
or cannot render. Once the plugin is loaded it serves every ``getCameraImage``
of the client, so the two are never mixed in one world.
"""

from __future__ import annotations

import contextlib
import ctypes
import logging
import math
import os
import pkgutil
import sys
import threading
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from concurrent.futures import TimeoutError as FutureTimeout
from dataclasses import dataclass
from typing import Any, Literal, TypeVar

import numpy as np

Backend = Literal["auto", "egl", "tiny"]
T = TypeVar("T")
GL_CALL_TIMEOUT_S = 120.0  # a render or scene build that takes longer is reported, not waited on
AXIS_TOLERANCE = 1e-6
AXIS_DODGE_RAD = 1e-5

log = logging.getLogger(__name__)


class RenderBackendError(RuntimeError):
    """The requested render backend cannot run on this machine."""


@contextlib.contextmanager
def quiet_stdout() -> Iterator[None]:
    """Silence C-level stdout and stderr: the EGL plugin prints its device choice and GL
    strings there on load and on each new image size (failures show in return codes)."""
    fds = []
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
            fds.append(stream.fileno())
        except (AttributeError, OSError, ValueError):  # replaced streams (pytest capture)
            continue
    _flush_c_stdio()
    saved = [os.dup(fd) for fd in fds]
    try:
        with open(os.devnull, "wb") as null:
            for fd in fds:
                os.dup2(null.fileno(), fd)
        yield
    finally:
        _flush_c_stdio()  # C's buffered output still belongs to /dev/null
        for fd, copy in zip(fds, saved, strict=True):
            os.dup2(copy, fd)
            os.close(copy)


def _flush_c_stdio() -> None:
    with contextlib.suppress(Exception):
        ctypes.CDLL(None).fflush(None)


def off_axis(
    eye: tuple[float, float, float], target: tuple[float, float, float]
) -> tuple[float, float, float]:
    """``target`` turned by AXIS_DODGE_RAD about the eye when the view is (nearly) along x or y.

    TinyRenderer does not clip triangles at the camera plane: a view exactly along a
    grid axis puts wall-mesh vertices (on a 5 cm grid) exactly on that plane, w = 0 in
    float32, and the rasterizer never returns (seen at yaw = pi/2 on the bundled map).
    A 1e-5 rad turn moves them off it and is invisible (0.4 mm at 40 m).
    """
    dx, dy = target[0] - eye[0], target[1] - eye[1]
    flat = math.hypot(dx, dy)
    if flat == 0.0 or min(abs(dx), abs(dy)) > AXIS_TOLERANCE * flat:
        return target
    c, s = math.cos(AXIS_DODGE_RAD), math.sin(AXIS_DODGE_RAD)
    return (eye[0] + c * dx - s * dy, eye[1] + s * dx + c * dy, target[2])


@dataclass(frozen=True)
class CameraImage:
    """One render: RGB, body id per pixel (-1 = nothing) and metric depth along the view axis."""

    rgb: np.ndarray  # H x W x 3 uint8
    seg: np.ndarray  # H x W int32
    depth: np.ndarray  # H x W float32, metres; far plane where nothing was hit


class Engine:
    """Owns the PyBullet client: connect, pick the renderer, render, disconnect.

    The EGL plugin's GL context belongs to the thread that loaded it: visual shapes
    created on another thread are silently never drawn, and a new image size set
    up on another thread segfaults (both seen with Mesa llvmpipe). So the client
    lives on one *GL thread*: :meth:`on_gl` runs a function there (directly when
    already on it), and connect, plugin, every body with a visual shape, every
    render and the disconnect go through it. Ray casts and collision queries touch
    no GL and run on the caller's thread; the world's lock serialises them all.
    """

    def __init__(self, backend: Backend = "auto") -> None:
        self._gl = ThreadPoolExecutor(max_workers=1, thread_name_prefix="sim-gl")
        self._gl_ident: int | None = None
        self.client = -1
        self._plugin = -1
        self._sizes: set[tuple[int, int]] = set()  # EGL prints its GL strings on each new size
        self.backend: Literal["egl", "tiny"] = "tiny"
        try:
            self.on_gl(self._connect, backend)
        except BaseException:
            self.close()
            raise

    def on_gl(self, fn: Callable[..., T], *args: Any, **kwargs: Any) -> T:
        """Run ``fn`` on the GL thread and return its result (or raise its exception)."""
        if threading.get_ident() == self._gl_ident:
            return fn(*args, **kwargs)
        future = self._gl.submit(self._mark_and_call, fn, args, kwargs)
        try:
            return future.result(timeout=GL_CALL_TIMEOUT_S)
        except FutureTimeout:
            raise RenderBackendError(
                f"the GL thread did not finish {getattr(fn, '__name__', fn)} "
                f"in {GL_CALL_TIMEOUT_S:.0f} s"
            ) from None

    def _mark_and_call(self, fn: Callable[..., T], args: tuple, kwargs: dict) -> T:
        self._gl_ident = threading.get_ident()
        return fn(*args, **kwargs)

    def _connect(self, backend: Backend) -> None:
        with quiet_stdout():  # the import prints pybullet's build time
            import pybullet  # noqa: PLC0415 - its import prints; quieted here

            self.client = pybullet.connect(pybullet.DIRECT)
        self.p: Any = pybullet
        if self.client < 0:
            raise RenderBackendError("pybullet.connect(DIRECT) failed")
        if backend in ("auto", "egl"):
            why = self._load_egl()
            if why is None:
                self.backend = "egl"
            elif backend == "egl":
                raise RenderBackendError(f"EGL renderer unavailable: {why}")
            else:
                log.info("EGL renderer unavailable (%s); using TinyRenderer", why)

    def _load_egl(self) -> str | None:
        """Load the plugin and prove it renders; the reason it cannot, or None."""
        loader = pkgutil.get_loader("eglRenderer")
        if loader is None or not hasattr(loader, "get_filename"):
            return "pybullet's eglRenderer module is not installed"
        with quiet_stdout():
            plugin = self.p.loadPlugin(
                loader.get_filename(), "_eglRendererPlugin", physicsClientId=self.client
            )
        if plugin < 0:
            return "loadPlugin(eglRenderer) failed (no EGL display?)"
        self._plugin = plugin
        try:
            with quiet_stdout():
                self._raw(8, 8, np.eye(4), np.eye(4))
        except Exception as exc:  # the plugin loaded but the driver cannot render
            self._unload()
            return f"test render failed: {exc}"
        return None

    def _unload(self) -> None:
        if self._plugin >= 0:
            with quiet_stdout():
                self.p.unloadPlugin(self._plugin, physicsClientId=self.client)
            self._plugin = -1

    def _raw(self, width: int, height: int, view: np.ndarray, proj: np.ndarray) -> tuple:
        renderer = (
            self.p.ER_BULLET_HARDWARE_OPENGL if self._plugin >= 0 else self.p.ER_TINY_RENDERER
        )
        return self.p.getCameraImage(
            width,
            height,
            viewMatrix=view.flatten(order="F").tolist(),
            projectionMatrix=proj.flatten(order="F").tolist(),
            renderer=renderer,
            shadow=0,
            physicsClientId=self.client,
        )

    def render(
        self,
        width: int,
        height: int,
        eye: tuple[float, float, float],
        target: tuple[float, float, float],
        *,
        vfov_deg: float,
        near: float,
        far: float,
    ) -> CameraImage:
        """Render from ``eye`` looking at ``target`` (z up), vertical FOV; on the GL thread."""
        if threading.get_ident() != self._gl_ident:
            return self.on_gl(
                self.render, width, height, eye, target, vfov_deg=vfov_deg, near=near, far=far
            )
        p = self.p
        target = off_axis(eye, target)
        view = np.asarray(p.computeViewMatrix(eye, target, (0.0, 0.0, 1.0))).reshape(4, 4).T
        proj = (
            np.asarray(p.computeProjectionMatrixFOV(vfov_deg, width / height, near, far))
            .reshape(4, 4)
            .T
        )
        if self._plugin >= 0 and (width, height) not in self._sizes:
            self._sizes.add((width, height))
            with quiet_stdout():
                _, _, rgba, zbuf, seg = self._raw(width, height, view, proj)
        else:
            _, _, rgba, zbuf, seg = self._raw(width, height, view, proj)
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3]
        z = np.asarray(zbuf, dtype=np.float64).reshape(height, width)
        depth = (far * near / (far - (far - near) * z)).astype(np.float32)
        mask = np.asarray(seg, dtype=np.int64).reshape(height, width)
        body = np.where(mask < 0, -1, mask & ((1 << 24) - 1)).astype(np.int32)
        return CameraImage(np.ascontiguousarray(rgb), body, depth)

    def _disconnect(self) -> None:
        if self.client < 0:
            return
        self._unload()
        with quiet_stdout(), contextlib.suppress(Exception):
            self.p.disconnect(physicsClientId=self.client)
        self.client = -1

    def close(self) -> None:
        """Disconnect on the GL thread and end it; idempotent."""
        if self._gl_ident is not None or self.client >= 0:
            with contextlib.suppress(RenderBackendError, RuntimeError):
                self.on_gl(self._disconnect)
        self._gl.shutdown(wait=True)
