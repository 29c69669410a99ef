"""Hardware contracts: data types, device interfaces and the registry.

Nothing here performs I/O or imports a backend, so the application and the
state machine can depend on these types without pulling in any bus library.
"""

from hal.devicestring import DeviceSpec, DeviceStringError
from hal.interfaces import Camera, Clock, EscBus, FlightController, Lidar
from hal.registry import BackendUnavailableError, build_device, parse_device, schemes
from hal.types import (
    Attitude,
    EscTelemetry,
    Frame,
    ImuSample,
    LaserScan,
    MotionCommand,
    Pose,
    WheelCommand,
)

__all__ = [
    "Attitude",
    "BackendUnavailableError",
    "Camera",
    "Clock",
    "DeviceSpec",
    "DeviceStringError",
    "EscBus",
    "EscTelemetry",
    "FlightController",
    "Frame",
    "ImuSample",
    "LaserScan",
    "Lidar",
    "MotionCommand",
    "Pose",
    "WheelCommand",
    "build_device",
    "parse_device",
    "schemes",
]
