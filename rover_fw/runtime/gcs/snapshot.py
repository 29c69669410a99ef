"""What the firmware tells the ground-station link, as one immutable value per tick.

The runtime builds a :class:`TelemetrySnapshot` from the newest device samples
and the state machine, and hands the link a callable returning it; the link
never reaches into the drivers, so it can run on its own thread.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

from hal.perception import Perception
from hal.types import Attitude, EscTelemetry, Pose, WheelCommand
from statemachine.table import IDLE

#: device names the snapshot may report health for (SYS_STATUS sensor bits in messages.py)
HEALTH_NAMES = ("fc", "esc", "lidar", "camera", "recorder", "supervisor")
#: drivers the snapshot may report reject counts for (NAMED_VALUE_INT ``rej_NAME``)
REJECT_NAMES = ("esc", "fc", "lidar", "camera")


@dataclass(frozen=True)
class TelemetrySnapshot:
    """The rover's state as the ground station should see it right now.

    ``health`` maps each device present (names in :data:`HEALTH_NAMES`) to
    whether it is healthy; a missing name means the device is absent.
    ``halt_reason`` is the supervisor's trip reason while it holds the wheels.
    ``rejects`` maps each driver present (names in :data:`REJECT_NAMES`) to its
    :meth:`~hal.interfaces.DeviceHealth.rejected` count, so bad input seen on the rover
    is seen on the ground too.
    """

    state: str = IDLE
    moving: bool = False  # the wheels may turn now (sent as the armed flag)
    attitude: Attitude | None = None
    pose: Pose | None = None
    esc: tuple[EscTelemetry | None, ...] = ()
    wheel_command: WheelCommand | None = None
    nearest_obstacle_m: float | None = None
    perception: Perception | None = None
    health: Mapping[str, bool] = field(default_factory=dict)
    halt_reason: str | None = None
    rejects: Mapping[str, int] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for what, names in (("health", HEALTH_NAMES), ("rejects", REJECT_NAMES)):
            unknown = sorted(set(getattr(self, what)) - set(names))
            if unknown:
                raise ValueError(
                    f"TelemetrySnapshot.{what} names {unknown} unknown; "
                    f"accepted: {', '.join(names)}"
                )
