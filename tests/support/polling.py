"""The one bounded wait of the suite: poll for an event with a deadline, never assert a timing.

Threaded and multi-process tests wait for something to happen (a frame, an ACK, a
counter); how long it took is never the assertion, so the deadline is generous and
a miss fails with what was awaited, for how long, and whatever context helps.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TypeVar

T = TypeVar("T")

#: Default deadline: far above anything on loopback or a loaded CI core.
DEFAULT_TIMEOUT_S = 10.0


def wait_until(
    predicate: Callable[[], T],
    *,
    what: str,
    timeout: float = DEFAULT_TIMEOUT_S,
    interval: float = 0.01,
    detail: Callable[[], str] | None = None,
) -> T:
    """The first truthy value of ``predicate()``, polled every ``interval`` s.

    Raises AssertionError ``waited <timeout> s for <what>`` (plus ``detail()``, e.g. a
    screen tail) once ``timeout`` s pass; the predicate runs once more at the deadline,
    so a slow poll never loses an event that came in meanwhile.
    """
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() >= deadline:
            break
        time.sleep(min(interval, max(deadline - time.monotonic(), 0.0)))
    extra = f"\n{detail()}" if detail is not None else ""
    raise AssertionError(f"waited {timeout:g} s for {what} (last value: {value!r}){extra}")
