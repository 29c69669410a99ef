"""Record types the recorder stores that have no hal type of their own."""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass

RUN_METADATA = "rover_fw.run"  # MCAP metadata: version, profile, time base, config
RECORDER_METADATA = "rover_fw.recorder"  # written at close: messages written and dropped


@dataclass(frozen=True)
class StateTransition:
    """One transition of the mission state machine, as recorded."""

    stamp: float
    source: str
    dest: str
    trigger: str = ""
    reason: str = ""


@dataclass(frozen=True)
class LogEntry:
    """One firmware log record, as the ``/log`` channel keeps it."""

    stamp: float  # rover clock when it was logged
    level: int  # Python logging level: 10 DEBUG, 20 INFO, 30 WARNING, 40 ERROR, 50 CRITICAL
    name: str  # the logger
    message: str
    file: str = ""
    line: int = 0


@dataclass(frozen=True)
class MapAlignment:
    """Where the odometry frame lies in the map; in simulation it follows the ground truth."""

    stamp: float
    x: float
    y: float
    yaw: float


@dataclass(frozen=True)
class RunMetadata:
    """An MCAP metadata record: ``rover_fw.run`` (config, version) or ``rover_fw.recorder``."""

    name: str
    values: Mapping[str, str]

    def config_dict(self) -> dict[str, object]:
        """The rover config of the run as a plain mapping (``RoverConfig.model_validate`` it)."""
        text = self.values.get("config")
        if text is None:
            raise KeyError(f"metadata {self.name!r} has no 'config' entry")
        data = json.loads(text)
        if not isinstance(data, dict):
            raise ValueError(f"metadata {self.name!r}: config is not a mapping")
        return data
