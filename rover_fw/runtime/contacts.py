"""Body contacts in the report: what touched what, and what the firmware did at that moment.

Only a simulator knows when the body touches something, so the contacts come from a
:class:`ContactSource` (the sim ``World``: ``contact_count`` and ``contacts``, stamped on
the mission clock). While one is given, the firmware keeps the command and the
supervisor's view of the control tick before each new contact (:class:`ControlView`);
at the end the touches are grouped into episodes: a body sliding along a wall for 2 s
is one :class:`ContactEpisode` with a duration and a count, not 200 rows.

Each episode gets a *cause*, read from the motion sent to the wheels against the
direction of the obstacle in the body frame (docs/safety.md, "Contacts"):

- ``halted after ...``: the supervisor was holding, the rover coasted in: the halt came
  too late for the motion of the last tick that moved, classified as below;
- ``turning``: rotating in place;
- ``driving into it``: the translation points at the obstacle (within 45 deg);
- ``sliding along it``: the translation is along the obstacle (45-100 deg);
- ``moving away``: the translation points away (momentum of an earlier motion);
- ``no command``: nothing was sent yet.

``while turning`` is added when the yaw rate exceeded :data:`TURNING_RAD_S`.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

from hal.types import wrap_angle

#: touches of one obstacle closer together than this are one episode
CONTACT_GAP_S = 0.25
#: a sent yaw rate above this makes a contact one "while turning"
TURNING_RAD_S = 0.3
_MOVING_M_S = 0.01

Motion3 = tuple[float, float, float]  # vx, vy (m/s, body frame x forward, y left), yaw rate


class Touch(Protocol):
    """One recorded contact (the sim's ``Contact``): robot centre, obstacle, unit normal."""

    @property
    def t(self) -> float: ...
    @property
    def x(self) -> float: ...
    @property
    def y(self) -> float: ...
    @property
    def kind(self) -> str: ...
    @property
    def name(self) -> str: ...
    @property
    def normal(self) -> tuple[float, float]: ...  # from the obstacle towards the robot


class ContactSource(Protocol):
    """Ground truth of body contacts: a running count and the newest touches, oldest first."""

    @property
    def contact_count(self) -> int: ...
    @property
    def contacts(self) -> Sequence[Touch]: ...


@dataclass(frozen=True)
class ControlView:
    """The command and the supervisor's view in one control tick."""

    t: float  # mission time
    command: Motion3  # the newest decision handed to the supervisor
    sent: Motion3  # body motion of the wheel command the supervisor sent
    halted: bool
    trips: tuple[str, ...]  # "check: reason" of every active trip
    nearest_obstacle_m: float | None
    yaw: float  # heading (rad, map frame): turns a contact normal into a body bearing


@dataclass(frozen=True)
class ContactEpisode:
    """Touches of one obstacle without a gap longer than :data:`CONTACT_GAP_S`."""

    t: float  # mission time of the first touch
    duration_s: float
    contacts: int  # blocked simulation steps in the episode
    x: float  # robot centre at the first touch (map frame)
    y: float
    kind: str  # what was touched: wall, box, shelf, target
    name: str
    bearing_deg: float  # the obstacle's direction, body frame (0 ahead, 90 left)
    cause: str
    view: ControlView | None  # the tick before the first touch


def classify(view: ControlView | None, bearing: float, moving: ControlView | None = None) -> str:
    """The cause of a contact with an obstacle at body ``bearing`` (rad); see the module.

    ``moving`` is the last tick before ``view`` that sent motion (for a halted ``view``).
    """
    if view is None:
        return "no command"
    if view.halted:
        return "halted" if moving is None else f"halted after {classify(moving, bearing)}"
    vx, vy, wz = view.sent
    if math.hypot(vx, vy) <= _MOVING_M_S:
        return "turning" if abs(wz) > _MOVING_M_S else "no command"
    off = abs(math.degrees(wrap_angle(math.atan2(vy, vx) - bearing)))
    what = "driving into it" if off <= 45 else "sliding along it" if off <= 100 else "moving away"
    return f"{what} while turning" if abs(wz) > TURNING_RAD_S else what


class ContactLog:
    """Keeps the view of the tick before each new contact; builds the episodes at the end."""

    def __init__(self, source: ContactSource) -> None:
        self.source = source
        self._start = self._seen = source.contact_count  # earlier contacts are not this mission's
        self._previous: ControlView | None = None
        self._moving: ControlView | None = None  # the newest tick that sent motion
        # (first contact index, the tick before it, the last tick that moved before it)
        self._views: list[tuple[int, ControlView | None, ControlView | None]] = []

    @property
    def count(self) -> int:
        """Contacts since the log began (every blocked step, not episodes)."""
        return self.source.contact_count - self._start

    def tick(self, view: ControlView) -> None:
        """After each control tick: remember ``view``; new contacts get the previous one."""
        count = self.source.contact_count
        if count > self._seen:
            self._views.append((self._seen, self._previous, self._moving))
            self._seen = count
        self._previous = view
        if not view.halted and any(abs(v) > _MOVING_M_S for v in view.sent):
            self._moving = view

    def episodes(self, started_at: float) -> list[ContactEpisode]:
        """The contacts since the log began, grouped; ``started_at``: mission clock at t = 0."""
        touches = list(self.source.contacts)
        first = self.source.contact_count - len(touches)  # index of touches[0]
        out: list[ContactEpisode] = []
        group: list[tuple[int, Touch]] = []
        for index, touch in enumerate(touches, start=first):
            if index < self._start:
                continue
            if group and (
                touch.t - group[-1][1].t > CONTACT_GAP_S or touch.name != group[-1][1].name
            ):
                out.append(self._episode(group, started_at))
                group = []
            group.append((index, touch))
        if group:
            out.append(self._episode(group, started_at))
        return out

    def _views_of(self, index: int) -> tuple[ControlView | None, ControlView | None]:
        k = bisect.bisect_right(self._views, index, key=lambda entry: entry[0])
        return self._views[k - 1][1:] if k else (None, None)

    def _episode(self, group: list[tuple[int, Touch]], started_at: float) -> ContactEpisode:
        index, first = group[0]
        view, moving = self._views_of(index)
        yaw = view.yaw if view is not None else 0.0
        bearing = wrap_angle(math.atan2(-first.normal[1], -first.normal[0]) - yaw)
        return ContactEpisode(
            t=first.t - started_at,
            duration_s=group[-1][1].t - first.t,
            contacts=len(group),
            x=first.x,
            y=first.y,
            kind=first.kind,
            name=first.name,
            bearing_deg=math.degrees(bearing),
            cause=classify(view, bearing, moving),
            view=view,
        )
