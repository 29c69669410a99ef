"""The running mission machine: the table of :mod:`statemachine.table` on ``transitions``.

``fire`` is the only way a trigger reaches the machine. A trigger that is not
allowed in the current state, or whose guard says no, is refused: logged,
recorded, and reported as ``False``; it never raises into the control loop.
Every transition taken is recorded with its time, states, trigger and reason.
"""

from __future__ import annotations

import logging
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from transitions import EventData, Machine, MachineError

from statemachine.table import IDLE, STATES, TRANSITIONS, callback_names

log = logging.getLogger(__name__)
# transitions logs every callback at INFO; the records below are the mission's log instead
logging.getLogger("transitions").setLevel(logging.WARNING)

HISTORY_LIMIT = 10_000


@dataclass(frozen=True)
class TransitionRecord:
    """One transition for the mission log."""

    time: float
    source: str
    dest: str
    trigger: str
    reason: str


@dataclass(frozen=True)
class Refusal:
    """A trigger the machine did not act on, and why."""

    time: float
    state: str
    trigger: str
    reason: str  # the caller's reason for asking
    why: str  # why it was refused


class _Model:
    """The object ``transitions`` drives: holds ``state`` and the named guards and callbacks."""

    state: str


class MissionMachine:
    """Builds the machine from the spec with the caller's guards and callbacks."""

    def __init__(
        self,
        callbacks: Mapping[str, Callable[[EventData], Any]],
        listener: Callable[[TransitionRecord], None] | None = None,
    ) -> None:
        missing = callback_names() - set(callbacks)
        if missing:
            raise ValueError(f"mission machine callbacks missing: {', '.join(sorted(missing))}")
        self.model = _Model()
        for name, func in callbacks.items():
            setattr(self.model, name, func)
        self.machine = Machine(
            model=self.model,
            states=list(STATES),
            transitions=[dict(t) for t in TRANSITIONS],
            initial=IDLE,
            auto_transitions=False,
            send_event=True,
            after_state_change=self._record,
        )
        self.listener = listener
        self.history: deque[TransitionRecord] = deque(maxlen=HISTORY_LIMIT)
        self.refusals: deque[Refusal] = deque(maxlen=HISTORY_LIMIT)
        self.refused_count = 0

    @property
    def state(self) -> str:
        return self.model.state

    @property
    def last_transition(self) -> TransitionRecord | None:
        return self.history[-1] if self.history else None

    def allowed(self) -> list[str]:
        """Triggers that have a transition out of the current state (guards not evaluated)."""
        return list(self.machine.get_triggers(self.state))

    def _record(self, event: EventData) -> None:
        record = TransitionRecord(
            time=float(event.kwargs.get("now", 0.0)),
            source=event.transition.source,
            dest=event.transition.dest or event.transition.source,
            trigger=event.event.name,
            reason=str(event.kwargs.get("reason", "")),
        )
        self.history.append(record)
        log.info(
            "mission %s -> %s on %s at %.2f: %s",
            record.source,
            record.dest,
            record.trigger,
            record.time,
            record.reason,
        )
        if self.listener is not None:
            self.listener(record)

    def _refuse(self, now: float, trigger: str, reason: str, why: str) -> bool:
        self.refused_count += 1
        self.refusals.append(Refusal(now, self.state, trigger, reason, why))
        log.warning("mission refused %r in state %s (%s): %s", trigger, self.state, reason, why)
        return False

    def fire(self, trigger: str, now: float, reason: str = "", **kwargs: Any) -> bool:
        """Try ``trigger``; True when a transition was taken, False (recorded) when refused."""
        if trigger not in self.allowed():
            return self._refuse(now, trigger, reason, f"not allowed from {self.state}")
        try:
            taken = bool(self.model.trigger(trigger, now=now, reason=reason, **kwargs))
        except MachineError as exc:
            return self._refuse(now, trigger, reason, str(exc))
        if not taken:
            return self._refuse(now, trigger, reason, "guard not met")
        return True
