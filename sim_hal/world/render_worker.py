"""A forked copy of the world's PyBullet client that draws the camera while the world steps.

PyBullet holds the GIL through a render, so a second thread draws nothing in parallel
(two TinyRenderer threads took 1.27x the time of one after the other). A child process
forked from the client after the scene is built holds every body, texture and mesh of
it at no cost of building; per frame it is told the camera's view and where the robot
stands (the one body that moves; the camera sits ahead of it and never sees it, but a
view back at its old spot would) and sends back the image. The parent meanwhile ticks
the LiDAR and the other devices, and with a camera latency (``sim.camera_latency_s``)
steps on until the frame is due. What the child draws is what the parent would: the
same client state, the same renderer; ``World`` falls back to drawing in process when
the child dies or errs, and forks a new one when a body is added or removed (the
scene's ``version``). TinyRenderer only: an EGL context does not survive a fork.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
import os
import threading
from collections.abc import Callable
from dataclasses import dataclass
from multiprocessing.connection import Connection
from typing import NoReturn, Protocol

from sim_hal.world.engine import GL_CALL_TIMEOUT_S, CameraImage, RenderBackendError

log = logging.getLogger(__name__)

STOP_TIMEOUT_S = 5.0


@dataclass(frozen=True)
class RenderRequest:
    """One view to draw: image size, camera, optics and the robot's place at that instant."""

    width: int
    height: int
    eye: tuple[float, float, float]
    look_at: tuple[float, float, float]
    hfov: float  # radians
    vfov_deg: float
    robot_xy: tuple[float, float]


class PendingRender(Protocol):
    """A render that may still be drawing; :meth:`result` waits for it."""

    def result(self) -> CameraImage: ...


@dataclass(frozen=True)
class DrawnRender:
    """A render already drawn (in process)."""

    image: CameraImage

    def result(self) -> CameraImage:
        return self.image


class RenderWorkerError(RenderBackendError):
    """The render worker died, timed out or failed a render."""


class WorkerRender:
    """A render sent to the worker; its result arrives in the order it was sent."""

    def __init__(
        self,
        worker: RenderWorker,
        seq: int,
        request: RenderRequest,
        fallback: Callable[[RenderRequest, RenderWorkerError], CameraImage],
    ) -> None:
        self.worker = worker
        self.seq = seq
        self.request = request
        self.fallback = fallback
        self._image: CameraImage | None = None

    def result(self) -> CameraImage:
        if self._image is None:
            try:
                self._image = self.worker.collect(self.seq)
            except RenderWorkerError as exc:
                self._image = self.fallback(self.request, exc)
        return self._image


class RenderWorker:
    """The forked renderer of one scene version; start with :meth:`fork` on the GL thread."""

    def __init__(self, version: int) -> None:
        self.version = version
        self.failed: str | None = None
        self._conn: Connection | None = None
        self._process: multiprocessing.process.BaseProcess | None = None
        self._sent = 0
        self._received = 0
        self._ready: dict[int, CameraImage] = {}
        self._reading = threading.Lock()

    def fork(self, draw: Callable[[RenderRequest], CameraImage]) -> None:
        """Fork the child that serves ``draw``; called on the thread that owns the client,
        so the child's only thread is that one (the engine's GL-thread checks hold)."""
        if multiprocessing.current_process().daemon:
            raise RenderWorkerError("a daemonic process (a multiprocessing.Pool's) has no children")
        ctx = multiprocessing.get_context("fork")
        parent, child = ctx.Pipe()
        process = ctx.Process(target=_serve, args=(child, parent, draw), daemon=True)
        process.start()
        child.close()
        self._conn = parent
        self._process = process

    def submit(self, request: RenderRequest) -> int:
        """Send one view; its sequence number, for :meth:`collect`."""
        if self._conn is None or self.failed is not None:
            raise RenderWorkerError(self.failed or "render worker not started")
        try:
            self._conn.send(request)
        except (OSError, ValueError) as exc:
            self._fail(f"cannot send a view: {exc}")
        self._sent += 1
        return self._sent

    def collect(self, seq: int) -> CameraImage:
        """The image of view ``seq``, receiving the ones before it on the way (one thread
        at a time reads the pipe: another thread's render may be waited for too)."""
        with self._reading:
            while seq not in self._ready:
                if self.failed is not None or self._conn is None:
                    raise RenderWorkerError(self.failed or "render worker closed")
                if self._received >= self._sent:
                    raise RenderWorkerError(f"view {seq} was never sent")
                self._receive_next()
            return self._ready.pop(seq)

    def _receive_next(self) -> None:
        """The next view's image into ``_ready`` (under ``_reading``)."""
        self._ready[self._received + 1] = self._receive()
        self._received += 1

    def _receive(self) -> CameraImage:
        assert self._conn is not None
        try:
            if not self._conn.poll(GL_CALL_TIMEOUT_S):
                self._fail(f"no render in {GL_CALL_TIMEOUT_S:.0f} s")
            reply = self._conn.recv()
        except (EOFError, OSError) as exc:
            self._fail(f"the worker is gone ({type(exc).__name__})")
        if isinstance(reply, str):
            self._fail(reply)
        rgb, seg, depth = reply
        return CameraImage(rgb, seg, depth)

    def retire(self) -> None:
        """Receive every view still being drawn (their renders keep their images), then
        stop: the scene changed, and a frame taken before the change shows it as it was."""
        with self._reading, contextlib.suppress(RenderWorkerError):
            while self.failed is None and self._conn is not None and self._received < self._sent:
                self._receive_next()
        self.close()

    def _fail(self, why: str) -> NoReturn:
        self.failed = why
        self.close()
        raise RenderWorkerError(why)

    def close(self) -> None:
        """Stop the child (it also stops when the parent's end of the pipe closes)."""
        conn, process = self._conn, self._process
        self._conn = self._process = None
        if conn is not None:
            with contextlib.suppress(OSError, ValueError):
                conn.send(None)
            conn.close()
        if process is not None:
            process.join(STOP_TIMEOUT_S)
            if process.is_alive():
                process.kill()
                process.join(STOP_TIMEOUT_S)


def _serve(
    conn: Connection, parent_end: Connection, draw: Callable[[RenderRequest], CameraImage]
) -> None:
    """The child: draw each view sent until told to stop or the parent goes away."""
    parent_end.close()
    # The parent's sockets, ptys and CAN buses are not the child's to keep open: a peer
    # must see them close when the parent closes them.
    keep = conn.fileno()
    os.closerange(3, keep)
    os.closerange(keep + 1, os.sysconf("SC_OPEN_MAX"))
    try:
        while True:
            try:
                request = conn.recv()
            except (EOFError, OSError):
                return
            if request is None:
                return
            try:
                image = draw(request)
            except Exception as exc:  # reported to the parent, which draws in process
                conn.send(f"render failed in the worker: {type(exc).__name__}: {exc}")
                continue
            conn.send((image.rgb, image.seg, image.depth))
    finally:
        conn.close()
        os._exit(0)  # nothing of the parent's (threads, atexit hooks) runs in the child
