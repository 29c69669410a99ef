"""Message schemas and JSON codecs of the mission recording (MCAP, Foxglove-readable)."""

from rover_fw.runtime.channels.codec import BY_TOPIC, BY_TYPE, CODECS, ChannelCodec, EncodeOptions
from rover_fw.runtime.channels.records import RunMetadata, StateTransition

__all__ = [
    "BY_TOPIC",
    "BY_TYPE",
    "CODECS",
    "ChannelCodec",
    "EncodeOptions",
    "RunMetadata",
    "StateTransition",
]
