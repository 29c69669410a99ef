"""Trip bookkeeping: which checks hold the rover, since when, and every change as an event.

The supervisor feeds the book one finding (or ``None``) per check per tick. The
book applies each check's resume rule: an AUTO trip ends once its cause has been
clear for ``resume_clear_s`` without a break; a LATCHED trip ends only through
:meth:`TripBook.reset`, and only if the cause is gone by then. Every start, end,
reset and refused reset is a :class:`SupervisorEvent` (time, check, reason, details).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field, replace
from enum import StrEnum
from typing import Any

from rover_fw.runtime.failsafes.base import Finding, ResumeRule

_TIME_EPS = 1e-9  # clock seconds summed in floating point


class EventKind(StrEnum):
    TRIP = "trip"  # a check started holding the rover
    RESUME = "resume"  # an AUTO trip ended by itself
    RESET = "reset"  # a LATCHED trip ended by an explicit reset
    RESET_REFUSED = "reset_refused"  # a reset was asked while the cause persists


@dataclass(frozen=True)
class SupervisorEvent:
    """One change of the supervisor's state, as recorded and shown to people."""

    time: float
    check: str
    kind: EventKind
    reason: str
    rule: ResumeRule
    details: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Trip:
    """An active hold. ``reason`` is the newest finding's; ``first_reason`` the one that tripped."""

    check: str
    rule: ResumeRule
    since: float
    first_reason: str
    reason: str
    details: Mapping[str, Any]
    clear_since: float | None = None  # cause gone since then (AUTO: resume pending)

    @property
    def cause_present(self) -> bool:
        return self.clear_since is None


@dataclass(frozen=True)
class ResetOutcome:
    cleared: tuple[str, ...]
    refused: Mapping[str, str]  # check -> why it stays


class TripBook:
    """Active trips by check name; not thread-safe (the supervisor holds its lock)."""

    def __init__(self, resume_clear_s: float) -> None:
        self.resume_clear_s = resume_clear_s
        self._active: dict[str, Trip] = {}

    def active(self) -> tuple[Trip, ...]:
        return tuple(self._active.values())

    def get(self, check: str) -> Trip | None:
        return self._active.get(check)

    def update(
        self, now: float, check: str, rule: ResumeRule, finding: Finding | None
    ) -> SupervisorEvent | None:
        """Apply one check's result for this tick; the event if the check's state changed."""
        trip = self._active.get(check)
        if finding is not None:
            if trip is None:
                self._active[check] = Trip(
                    check, rule, now, finding.reason, finding.reason, finding.details
                )
                return SupervisorEvent(
                    now, check, EventKind.TRIP, finding.reason, rule, finding.details
                )
            self._active[check] = replace(
                trip, reason=finding.reason, details=finding.details, clear_since=None
            )
            return None
        if trip is None:
            return None
        clear_since = trip.clear_since if trip.clear_since is not None else now
        if rule is ResumeRule.AUTO and now - clear_since >= self.resume_clear_s - _TIME_EPS:
            del self._active[check]
            held = now - trip.since
            return SupervisorEvent(
                now,
                check,
                EventKind.RESUME,
                f"clear for {now - clear_since:.2f} s after: {trip.first_reason}",
                rule,
                {"held_s": held},
            )
        self._active[check] = replace(trip, clear_since=clear_since)
        return None

    def reset(
        self,
        now: float,
        checks: Iterable[str] | None,
        recheck: Callable[[str], Finding | None],
        by: str,
    ) -> tuple[ResetOutcome, list[SupervisorEvent]]:
        """End the named LATCHED trips (all when ``checks`` is None) whose cause is gone.

        ``recheck(name)`` runs the check's reset hook and re-evaluates it on the
        newest observation; a finding means the cause persists and the trip stays.
        """
        wanted = set(self._active) if checks is None else set(checks)
        cleared: list[str] = []
        refused: dict[str, str] = {}
        events: list[SupervisorEvent] = []
        for name in sorted(wanted):
            trip = self._active.get(name)
            if trip is None:
                continue
            if trip.rule is ResumeRule.AUTO:
                if checks is not None:
                    refused[name] = (
                        f"resumes by itself once clear for {self.resume_clear_s:.2f} s: "
                        f"{trip.reason}"
                    )
                continue
            finding = recheck(name)
            if finding is None:
                del self._active[name]
                cleared.append(name)
                events.append(
                    SupervisorEvent(
                        now,
                        name,
                        EventKind.RESET,
                        f"reset by {by} after: {trip.first_reason}",
                        trip.rule,
                        {"by": by, "held_s": now - trip.since},
                    )
                )
            else:
                refused[name] = f"cause persists: {finding.reason}"
                self._active[name] = replace(
                    trip, reason=finding.reason, details=finding.details, clear_since=None
                )
                events.append(
                    SupervisorEvent(
                        now,
                        name,
                        EventKind.RESET_REFUSED,
                        f"reset by {by} refused: {finding.reason}",
                        trip.rule,
                        {"by": by},
                    )
                )
        return ResetOutcome(tuple(cleared), refused), events
