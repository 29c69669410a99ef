"""The mission recording's channels, in two profiles (docs/recording.md)."""

from __future__ import annotations

from functools import cache

from rover_fw.config.schema import RoverConfig
from rover_fw.runtime.channels import foxglove, ros2
from rover_fw.runtime.channels.codec import (
    RECORDABLE,
    ChannelEncoder,
    Encoded,
    Profile,
    ReadContext,
    Topic,
)
from rover_fw.runtime.channels.records import (
    RECORDER_METADATA,
    RUN_METADATA,
    LogEntry,
    MapAlignment,
    RunMetadata,
    StateTransition,
)
from rover_fw.runtime.channels.scene import GridMap, TimeBase

PROFILES = ("foxglove", "ros2")


def profile(name: str, config: RoverConfig | None = None) -> Profile:
    """The profile called ``name``; ``config`` sets what the ros2 scans carry (range limits)."""
    if name == "foxglove":
        return foxglove.PROFILE
    if name == "ros2":
        return ros2.profile(config or RoverConfig())
    raise ValueError(f"unknown recording profile {name!r}: expected one of {PROFILES}")


@cache
def profile_for_encoding(schema_encoding: str) -> Profile | None:
    """The profile whose channels use ``schema_encoding`` (what a reader finds in a file)."""
    if schema_encoding == "jsonschema":
        return foxglove.PROFILE
    if schema_encoding == "ros2msg":
        return ros2.profile(RoverConfig())
    return None


__all__ = [
    "PROFILES",
    "RECORDABLE",
    "RECORDER_METADATA",
    "RUN_METADATA",
    "ChannelEncoder",
    "Encoded",
    "GridMap",
    "LogEntry",
    "MapAlignment",
    "Profile",
    "ReadContext",
    "RunMetadata",
    "StateTransition",
    "TimeBase",
    "Topic",
    "profile",
    "profile_for_encoding",
]
