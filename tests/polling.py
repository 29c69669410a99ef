"""Bounded polling for the threaded tests: wait for a condition with a deadline, never a timing."""

from __future__ import annotations

import time
from collections.abc import Callable


def wait_until(predicate: Callable[[], bool], timeout: float = 8.0, poll_s: float = 0.01) -> bool:
    """True as soon as ``predicate()`` holds; its last value once ``timeout`` s have passed."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(poll_s)
    return predicate()
