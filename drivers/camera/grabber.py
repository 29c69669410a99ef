"""A camera whose grabber thread keeps only the newest frame and reopens a lost source.

The pipeline must act on the newest image, never on a queue of stale ones, so the
thread overwrites a single slot and ``read`` hands out each frame at most once. A
source is lost after ``camera.reopen_after_failures`` failed reads in a row (the
end of a video file counts) or ``camera.reopen_after_s`` without a frame; it is
then closed and reopened, with a pause between failed attempts.
"""

from __future__ import annotations

import threading
from abc import abstractmethod

import numpy as np

from drivers.clock import SystemClock
from hal.interfaces import Camera, Clock
from hal.settings import CameraSettings
from hal.types import ColorOrder, Frame

_IDLE_S = 0.01
_REOPEN_PAUSE_S = 0.5


class CameraOpenError(RuntimeError):
    """The source could not be opened at start-up; the message names it and why."""


Grab = tuple[np.ndarray, ColorOrder, float]  # image, its channel order, capture stamp


class GrabbingCamera(Camera):
    """Base of the OpenCV and GenICam backends: subclasses open, grab and release."""

    def __init__(
        self, name: str, settings: CameraSettings | None = None, clock: Clock | None = None
    ) -> None:
        super().__init__()
        self.name = name
        self.settings = settings or CameraSettings()
        self.clock = clock or SystemClock()
        self.order = ColorOrder(self.settings.color_order)
        self._cond = threading.Condition()
        self._frame: Frame | None = None
        self._handed_out = -1
        self._seq = 0
        self._stop = threading.Event()
        self._first_open = threading.Event()
        self._open_error: BaseException | None = None
        self._closed = False
        self._thread = threading.Thread(target=self._run, name=f"camera-{name}", daemon=True)
        self._thread.start()
        if not self._first_open.wait(self.settings.open_timeout_s):
            self.close()
            raise CameraOpenError(
                f"camera {name}: not open after "
                f"camera.open_timeout_s={self.settings.open_timeout_s}"
            )
        if self._open_error is not None:
            self.close()
            raise CameraOpenError(f"camera {name}: {self._open_error}") from self._open_error

    # -- backend hooks -------------------------------------------------------------------
    @abstractmethod
    def _open(self) -> None:
        """Open the source or raise an exception saying why not."""

    @abstractmethod
    def _grab(self) -> Grab | None:
        """Wait (bounded) for the next image; ``None`` when the read failed."""

    @abstractmethod
    def _release(self) -> None:
        """Close the source; must tolerate a half-open one."""

    # -- Camera ----------------------------------------------------------------------------
    def read(self, timeout: float = 1.0) -> Frame | None:
        with self._cond:
            fresh = self._cond.wait_for(
                lambda: self._frame is not None and self._frame.seq > self._handed_out, timeout
            )
            if not fresh or self._frame is None:
                return None
            self._handed_out = self._frame.seq
            return self._frame

    def frames_grabbed(self) -> int:
        """Frames the grabber produced so far (read or overwritten)."""
        with self._cond:
            return self._seq

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._stop.set()
        if threading.current_thread() is not self._thread:
            self._thread.join(timeout=5.0)

    # -- grabber thread -----------------------------------------------------------------------
    def _run(self) -> None:
        try:
            self._open()
        except Exception as exc:  # reported to the constructor, which raises it
            self._open_error = exc
            self._safe_release()
            self._first_open.set()
            return
        self._first_open.set()
        try:
            self._grab_loop()
        finally:
            self._safe_release()

    def _grab_loop(self) -> None:
        failures = 0
        last_good = self.clock.now()
        while not self._stop.is_set():
            try:
                grabbed = self._grab()
            except Exception as exc:  # a driver error is a failed read, never the end
                self.health.error("read_errors", f"camera {self.name}: {exc!r}")
                grabbed = None
            now = self.clock.now()
            if grabbed is not None and self._store(*grabbed):
                failures = 0
                last_good = now
                continue
            failures += 1
            self.health.count("read_failures")
            stale = now - last_good >= self.settings.reopen_after_s
            if failures >= self.settings.reopen_after_failures or stale:
                self._reopen()
                failures = 0
                last_good = self.clock.now()
            else:
                self._stop.wait(_IDLE_S)

    def _store(self, image: np.ndarray, order: ColorOrder, stamp: float) -> bool:
        if order is not self.order:
            image = np.ascontiguousarray(image[:, :, ::-1])
        try:
            with self._cond:
                frame = Frame(image=image, stamp=stamp, color_order=self.order, seq=self._seq + 1)
                self._seq += 1
                self._frame = frame
                self._cond.notify_all()
        except ValueError as exc:
            self.health.error("bad_frames", f"camera {self.name}: {exc}")
            return False
        self.health.count("frames")
        return True

    def _reopen(self) -> None:
        self.health.error("reopens", f"camera {self.name} lost: closing and reopening")
        while not self._stop.is_set():
            self._safe_release()
            try:
                self._open()
                return
            except Exception as exc:
                self.health.error("open_failures", f"camera {self.name}: reopen failed: {exc}")
                self._stop.wait(min(_REOPEN_PAUSE_S, self.settings.reopen_after_s))

    def _safe_release(self) -> None:
        try:
            self._release()
        except Exception as exc:
            self.health.error("release_errors", f"camera {self.name}: {exc!r}")
