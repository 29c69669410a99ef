"""Record types the recorder stores that have no hal type of their own."""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass


@dataclass(frozen=True)
class StateTransition:
    """One transition of the mission state machine, as recorded."""

    stamp: float
    source: str
    dest: str
    trigger: str = ""
    reason: str = ""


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
