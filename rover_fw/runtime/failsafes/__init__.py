"""The supervisor's checks, one module each; ``docs/safety.md`` lists every trip and its rule."""

from rover_fw.runtime.failsafes.base import (
    BodyMotion,
    Failsafe,
    Finding,
    Observation,
    ResumeRule,
    ScanView,
)
from rover_fw.runtime.failsafes.distance import DistanceLimit, OdometryHealth
from rover_fw.runtime.failsafes.esc import EscErrors, EscTelemetryLoss
from rover_fw.runtime.failsafes.estop import EStop
from rover_fw.runtime.failsafes.fc_link import FcLink
from rover_fw.runtime.failsafes.lidar import (
    CorridorGeometry,
    LidarHealth,
    LidarProximity,
    ScanViewer,
    corridor_hits,
)
from rover_fw.runtime.failsafes.timing import TickTiming
from rover_fw.runtime.failsafes.watchdog import CommandWatchdog

__all__ = [
    "BodyMotion",
    "CommandWatchdog",
    "CorridorGeometry",
    "DistanceLimit",
    "EStop",
    "EscErrors",
    "EscTelemetryLoss",
    "Failsafe",
    "FcLink",
    "Finding",
    "LidarHealth",
    "LidarProximity",
    "Observation",
    "OdometryHealth",
    "ResumeRule",
    "ScanView",
    "ScanViewer",
    "TickTiming",
    "corridor_hits",
]
