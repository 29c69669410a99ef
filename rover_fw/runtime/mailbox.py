"""A one-element mailbox where the newest item wins.

Pipeline stages hand results on through these so that a slow consumer drops
stale items instead of queueing them: latency stays bounded by one item.
"""

from __future__ import annotations

import threading
from typing import Generic, TypeVar

T = TypeVar("T")


class Closed(Exception):  # noqa: N818 - a signal, not an error
    """The mailbox was closed while waiting."""


class LatestSlot(Generic[T]):
    """Holds at most one item; ``put`` replaces an untaken item and counts it dropped."""

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._item: T | None = None
        self._full = False
        self._closed = False
        self.dropped = 0
        self.delivered = 0

    def put(self, item: T) -> None:
        with self._cond:
            if self._full:
                self.dropped += 1
            self._item = item
            self._full = True
            self._cond.notify_all()

    def get(self, timeout: float) -> T | None:
        """The newest untaken item, waiting up to ``timeout`` s; ``None`` on time-out.

        Raises :class:`Closed` once the mailbox is closed and empty.
        """
        with self._cond:
            if not self._full and not self._closed:
                self._cond.wait(timeout)
            if self._full:
                item = self._item
                self._item = None
                self._full = False
                self.delivered += 1
                return item
            if self._closed:
                raise Closed
            return None

    def peek(self) -> T | None:
        with self._cond:
            return self._item

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify_all()
