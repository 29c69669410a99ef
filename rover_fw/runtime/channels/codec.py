"""Recording profiles and the encoder that turns recorded objects into their messages.

A :class:`Profile` is one way of writing the same channels: ``foxglove`` (JSON with
the official Foxglove schemas) or ``ros2`` (CDR with ROS 2 messages). The
:class:`ChannelEncoder` expands each recorded object into the messages of every
channel it feeds (a pose: odometry, transforms, trajectory), the same for both
profiles, and the profile spells them. Decoding goes the other way, per channel.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

from hal.perception import Perception
from hal.types import ColorOrder, Frame, LaserScan, MotionCommand, Pose, WheelCommand
from rover_fw.config.schema import RoverConfig
from rover_fw.runtime.channels import topics
from rover_fw.runtime.channels.records import LogEntry, MapAlignment, StateTransition
from rover_fw.runtime.channels.scene import GridMap, JpegImage, SceneState, TimeBase
from rover_fw.runtime.trips import SupervisorEvent
from statemachine.look_around import LookAroundResult

Json = dict[str, Any]


@dataclass
class ReadContext:
    """What decoding needs beyond one message: the run's time base and source, the odometer."""

    timebase: TimeBase = field(default_factory=lambda: TimeBase(0.0, 0))
    perception_source: str = "clip"
    publish_ns: int = 0
    sequence: int = 0
    distances: dict[int, float] = field(default_factory=dict)  # ros2: odometer by publish time


@dataclass(frozen=True)
class Topic:
    """One channel: its schema, and how a value becomes a message and a message a record."""

    topic: str
    schema_name: str
    schema: bytes
    encode: Callable[[Any, TimeBase], Any]
    decode: Callable[[Any, ReadContext], Any] | None = None  # None: derived, not read back
    kind: type | None = None  # what decode returns (for Recording(kinds=...))


@dataclass(frozen=True)
class Profile:
    name: str
    mcap_profile: str  # the MCAP header's profile ("ros2" lets ros2 bag take the file)
    schema_encoding: str
    message_encoding: str
    topics: Mapping[str, Topic]
    serializer: Callable[[Topic], Callable[[Any], bytes]]
    deserializer: Callable[[Topic], Callable[[bytes], Any]]


@dataclass(frozen=True)
class Encoded:
    topic: str
    data: bytes
    publish_ns: int
    sequence: int


#: the channel of each type recorded as is
TOPIC_OF: dict[type, str] = {
    Perception: topics.PERCEPTION,
    StateTransition: topics.STATE,
    MotionCommand: topics.MOTION,
    WheelCommand: topics.WHEEL,
    LaserScan: topics.LIDAR,
    SupervisorEvent: topics.EVENTS,
    LogEntry: topics.LOG,
}
#: everything :meth:`ChannelEncoder.encode` takes
RECORDABLE: frozenset[type] = frozenset(
    {*TOPIC_OF, Frame, Pose, MapAlignment, GridMap, LookAroundResult}
)


def stamp_of(value: Any) -> float:
    return float(value.time if isinstance(value, SupervisorEvent) else value.stamp)


class ChannelEncoder:
    """Recorded objects -> encoded messages of one profile; keeps the scene between them."""

    def __init__(
        self,
        profile: Profile,
        config: RoverConfig,
        timebase: TimeBase,
        *,
        target_label: str = "",
    ) -> None:
        self.profile = profile
        self.timebase = timebase
        self.jpeg_quality = config.recorder.jpeg_quality
        self.state = SceneState(config, target_label)
        self._serialize = {t.topic: profile.serializer(t) for t in profile.topics.values()}

    def encode(self, item: object) -> list[Encoded]:
        """Every message ``item`` makes; raises on a value the profile cannot hold."""
        out = []
        for topic, value in self._values(item):
            spec = self.profile.topics.get(topic)
            if spec is None:  # this profile has no such channel
                continue
            message = spec.encode(value, self.timebase)
            out.append(
                Encoded(
                    topic,
                    self._serialize[topic](message),
                    self.timebase.ns(stamp_of(value)),
                    int(getattr(value, "seq", 0)) % 2**32,
                )
            )
        return out

    def _values(self, item: object) -> list[tuple[str, Any]]:
        state = self.state
        if isinstance(item, Frame):
            image = jpeg(item, self.jpeg_quality)
            return [(topics.CAMERA, image), (topics.CALIBRATION, state.calibration(image))]
        if isinstance(item, Pose):
            values: list[tuple[str, Any]] = [
                (topics.ODOMETRY_DISTANCE, item),  # before the pose it belongs to
                (topics.ODOMETRY, item),
                (topics.TF, state.transforms(item)),
            ]
            trajectory = state.trajectory(item)
            return values + ([(topics.TRAJECTORY, trajectory)] if trajectory else [])
        if isinstance(item, MapAlignment):
            state.alignment = (item.x, item.y, item.yaw)  # the next transforms carry it
            return []
        if isinstance(item, GridMap):
            scene = state.with_map(item)
            return [(topics.MAP, item)] + ([(topics.SCENE, scene)] if scene else [])
        if isinstance(item, LookAroundResult):
            scene = state.with_look_around(item)
            return [(topics.SCENE, scene)] if scene else []
        return [(TOPIC_OF[type(item)], item)]


def jpeg(frame: Frame, quality: int) -> JpegImage:
    bgr = frame.image if frame.color_order is ColorOrder.BGR else frame.image[:, :, ::-1]
    ok, data = cv2.imencode(".jpg", np.ascontiguousarray(bgr), [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise ValueError(f"JPEG encoding failed for a {frame.width}x{frame.height} frame")
    return JpegImage(
        data.tobytes(), frame.stamp, frame.seq, frame.color_order, frame.width, frame.height
    )


def unjpeg(data: bytes, stamp: float, order: ColorOrder, seq: int) -> Frame:
    bgr = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_COLOR)
    if bgr is None:
        raise ValueError("camera frame is not a decodable JPEG")
    image = bgr if order is ColorOrder.BGR else np.ascontiguousarray(bgr[:, :, ::-1])
    return Frame(image, stamp, order, seq)
