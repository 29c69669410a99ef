"""GenICam camera through ``harvesters``: FLIR (Spinnaker GenTL) and any GenTL producer.

``genicam:PRODUCER.cti[?serial=SN&pixel_format=PFNC]``: the producer is loaded,
the camera with serial SN (else the first one) is opened, width, height and frame
rate are set from ``camera.*`` where the device lets us (refusals are counted as
``setting_refused``, not fatal: sensors have fixed steps and limits), and
acquisition starts. Buffers are converted by :mod:`drivers.camera.pixels` and
stamped with the host clock on arrival: many producers (the simulated one too)
have no device timestamps, and the pipeline measures latency on the host clock.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from drivers.camera.grabber import CameraOpenError, Grab, GrabbingCamera
from drivers.camera.pixels import PixelFormatError, to_image
from hal.devicestring import DeviceSpec
from hal.interfaces import Clock
from hal.settings import CameraSettings, DeviceSettings

_FETCH_TIMEOUT_S = 1.0


class GenicamCamera(GrabbingCamera):
    """``genicam:`` backend of :class:`hal.interfaces.Camera`."""

    def __init__(
        self,
        producer: str,
        serial: str | None = None,
        pixel_format: str | None = None,
        settings: CameraSettings | None = None,
        clock: Clock | None = None,
    ) -> None:
        self.producer = producer
        self.serial = serial
        self.pixel_format = pixel_format
        self._harvester: Any = None
        self._acquirer: Any = None
        super().__init__(f"genicam:{Path(producer).name}:{serial or 'first'}", settings, clock)

    @classmethod
    def from_spec(
        cls,
        spec: DeviceSpec,
        config: DeviceSettings | None = None,
        clock: Clock | None = None,
        **_: object,
    ) -> GenicamCamera:
        return cls(
            str(spec.args["producer"]),
            spec.option("serial"),
            spec.option("pixel_format"),
            (config or DeviceSettings()).camera,
            clock,
        )

    def _open(self) -> None:
        from harvesters.core import Harvester  # noqa: PLC0415 - loads the GenTL C++ runtime

        if not Path(self.producer).is_file():
            raise CameraOpenError(f"GenTL producer {self.producer} does not exist")
        harvester = Harvester()
        self._harvester = harvester
        harvester.add_file(self.producer, check_validity=True)
        harvester.update()
        found = [str(d.serial_number) for d in harvester.device_info_list]
        if not found:
            raise CameraOpenError(f"producer {self.producer} finds no camera")
        if self.serial is not None and self.serial not in found:
            raise CameraOpenError(f"no camera with serial {self.serial}; found {found}")
        self._acquirer = harvester.create({"serial_number": self.serial} if self.serial else 0)
        self._configure(self._acquirer.remote_device.node_map)
        self._acquirer.start()

    def _configure(self, nodes: Any) -> None:
        wanted: list[tuple[str, Any]] = []
        if self.pixel_format is not None:
            wanted.append(("PixelFormat", self.pixel_format))
        wanted += [
            ("Width", self.settings.width),
            ("Height", self.settings.height),
            ("AcquisitionFrameRateEnable", True),  # FLIR/Spinnaker gate for the rate
            ("AcquisitionFrameRate", float(self.settings.fps)),
        ]
        for name, value in wanted:
            if not nodes.has_node(name):
                continue
            try:
                getattr(nodes, name).value = value
            except Exception as exc:  # read-only, out of range, wrong increment
                self.health.error("setting_refused", f"{self.name}: {name}={value!r}: {exc}")

    def _grab(self) -> Grab | None:
        from genicam.gentl import TimeoutException  # noqa: PLC0415 - with the GenTL runtime

        try:
            with self._acquirer.fetch(timeout=_FETCH_TIMEOUT_S) as buffer:
                stamp = self.clock.now()
                component = buffer.payload.components[0]
                image, order = to_image(
                    component.data, component.width, component.height, component.data_format
                )
        except TimeoutException:
            return None
        except PixelFormatError as exc:
            self.health.error("bad_frames", f"{self.name}: {exc}")
            return None
        return image, order, stamp

    def _release(self) -> None:
        acquirer, self._acquirer = self._acquirer, None
        harvester, self._harvester = self._harvester, None
        if acquirer is not None:
            acquirer.stop()
            acquirer.destroy()
        if harvester is not None:
            harvester.reset()
