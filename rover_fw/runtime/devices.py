"""The rover's device set, built from the config's device strings through the registry."""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any

from hal.interfaces import Camera, Clock, EscBus, FlightController, Lidar
from hal.registry import build_device
from rover_fw.config.schema import RoverConfig

log = logging.getLogger(__name__)


@dataclass
class DeviceSet:
    """Every device the firmware talks to; the same class on the rover and in simulation."""

    clock: Clock
    esc: EscBus
    fc: FlightController
    camera: Camera
    lidar: Lidar | None

    @classmethod
    def from_config(cls, config: RoverConfig, **context: Any) -> DeviceSet:
        """Build each device from ``config.devices``; ``context`` reaches every backend.

        A device that fails to open closes the ones opened before it, so a bad
        string for the camera never leaves the ESC bus transmitting.
        """
        dev = config.devices
        clock = context.pop("clock", None) or build_device("clock", dev.clock, **context)
        opened: list[Any] = []
        try:
            for kind, text in (("esc", dev.esc), ("fc", dev.fc), ("camera", dev.camera)):
                opened.append(build_device(kind, text, config=config, clock=clock, **context))
            lidar = (
                build_device("lidar", dev.lidar, config=config, clock=clock, **context)
                if dev.lidar is not None
                else None
            )
        except BaseException:
            for device in reversed(opened):
                device.close()
            raise
        esc, fc, camera = opened
        return cls(clock=clock, esc=esc, fc=fc, camera=camera, lidar=lidar)

    def close(self) -> None:
        """Close every device, the ESC bus last so the wheels get zero until the end."""
        for device in (self.camera, self.lidar, self.fc, self.esc):
            if device is None:
                continue
            try:
                device.close()
            except Exception:
                log.exception("closing %s failed", type(device).__name__)
