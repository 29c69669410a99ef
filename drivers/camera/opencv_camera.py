"""OpenCV camera: a V4L2/UVC device, a GStreamer pipeline or a video file.

``opencv:0`` or ``opencv:/dev/video0`` (V4L2), ``opencv:gst:PIPELINE`` (needs an
OpenCV built with GStreamer; the pipeline must end in an appsink delivering BGR),
``opencv:PATH`` (a video file, played at ``camera.fps`` and restarted at its end,
so a recording stands in for a live camera). The capture stamp is taken when
``grab()`` returns, before decoding, which is the closest host time to exposure.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import numpy as np

from drivers.camera.grabber import CameraOpenError, Grab, GrabbingCamera
from hal.devicestring import DeviceSpec
from hal.interfaces import Clock
from hal.settings import CameraSettings, DeviceSettings
from hal.types import ColorOrder

APIS = ("device", "gstreamer", "file")


class OpenCvCamera(GrabbingCamera):
    """``opencv:`` backend of :class:`hal.interfaces.Camera`."""

    def __init__(
        self,
        source: str | int,
        api: str = "file",
        settings: CameraSettings | None = None,
        clock: Clock | None = None,
    ) -> None:
        if api not in APIS:
            raise ValueError(f"OpenCV api {api!r} is not one of {', '.join(APIS)}")
        if api == "gstreamer" and not cv2.videoio_registry.hasBackend(cv2.CAP_GSTREAMER):
            raise CameraOpenError(
                "this OpenCV build has no GStreamer backend (see cv2.getBuildInformation()); "
                "use a V4L2 device or a video file"
            )
        self.source = source
        self.api = api
        self._cap: Any = None
        self._next_due = 0.0
        super().__init__(f"opencv:{source}", settings, clock)

    @classmethod
    def from_spec(
        cls,
        spec: DeviceSpec,
        config: DeviceSettings | None = None,
        clock: Clock | None = None,
        **_: object,
    ) -> OpenCvCamera:
        settings = (config or DeviceSettings()).camera
        return cls(spec.args["source"], str(spec.args["api"]), settings, clock)

    def _open(self) -> None:
        if self.api == "file" and not Path(str(self.source)).is_file():
            raise CameraOpenError(f"video file {self.source} does not exist")
        if self.api == "device":
            cap = cv2.VideoCapture(self.source, cv2.CAP_V4L2)
        elif self.api == "gstreamer":
            cap = cv2.VideoCapture(str(self.source), cv2.CAP_GSTREAMER)
        else:
            cap = cv2.VideoCapture(str(self.source))
        if not cap.isOpened():
            cap.release()
            raise CameraOpenError(f"OpenCV could not open {self.api} source {self.source!r}")
        if self.api == "device":
            cap.set(cv2.CAP_PROP_FRAME_WIDTH, self.settings.width)
            cap.set(cv2.CAP_PROP_FRAME_HEIGHT, self.settings.height)
            cap.set(cv2.CAP_PROP_FPS, self.settings.fps)
            cap.set(cv2.CAP_PROP_BUFFERSIZE, 1)  # the driver queue holds stale frames
        self._cap = cap
        self._next_due = self.clock.now()

    def _grab(self) -> Grab | None:
        if self.api == "file":
            self._pace()
        if not self._cap.grab():
            return None
        stamp = self.clock.now()
        ok, image = self._cap.retrieve()
        if not ok or image is None:
            return None
        return _as_bgr(image), ColorOrder.BGR, stamp

    def _pace(self) -> None:
        """Deliver a file's frames at camera.fps instead of as fast as they decode."""
        wait = self._next_due - self.clock.now()
        if wait > 0:
            self._stop.wait(wait)
        self._next_due = max(self._next_due + 1.0 / self.settings.fps, self.clock.now())

    def _release(self) -> None:
        cap, self._cap = self._cap, None
        if cap is not None:
            cap.release()


def _as_bgr(image: np.ndarray) -> np.ndarray:
    if image.ndim == 2:
        return cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    if image.shape[2] == 4:
        return cv2.cvtColor(image, cv2.COLOR_BGRA2BGR)
    return image
