"""A minimal Foxglove WebSocket client (``foxglove.sdk.v1``), to watch the live view in tests."""

from __future__ import annotations

import json
import struct
import threading
import time
from typing import Any

from websockets.sync.client import ClientConnection, connect

SUBPROTOCOL = "foxglove.sdk.v1"
MESSAGE_DATA = 0x01  # binary opcode: subscription id u32, log time u64, payload


class LiveClient:
    """Connects, learns the advertised channels, subscribes by topic, reads message data.

    A context manager: ``with LiveClient(url) as client: ...`` closes the connection.
    """

    def __init__(self, url: str, timeout: float = 10.0) -> None:
        self._connect = connect(
            url, subprotocols=[SUBPROTOCOL], open_timeout=timeout, close_timeout=1.0
        )
        self.ws: ClientConnection = self._connect.__enter__()
        self.channels: dict[str, dict[str, Any]] = {}  # topic -> advertised channel
        self._topics: dict[int, str] = {}  # subscription id -> topic

    def __enter__(self) -> LiveClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self._connect.__exit__(None, None, None)

    def wait_for_channels(self, topics: set[str], timeout: float = 10.0) -> None:
        deadline = time.monotonic() + timeout
        while not topics <= set(self.channels):
            self._read(max(deadline - time.monotonic(), 0.01))
            if time.monotonic() > deadline:
                raise TimeoutError(f"channels {sorted(topics - set(self.channels))} never came")

    def subscribe(self, topics: set[str]) -> None:
        subscriptions = []
        for topic in sorted(topics):
            sub = len(self._topics) + 1
            self._topics[sub] = topic
            subscriptions.append({"id": sub, "channelId": self.channels[topic]["id"]})
        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subscriptions}))

    def read(self, timeout: float) -> tuple[str, int, bytes] | None:
        """The next message on a subscription: (topic, log time ns, payload); None if none came."""
        return self._read(timeout)

    def _read(self, timeout: float) -> tuple[str, int, bytes] | None:
        try:
            frame = self.ws.recv(timeout=timeout)
        except TimeoutError:
            return None
        if isinstance(frame, str):
            message = json.loads(frame)
            if message.get("op") == "advertise":
                self.channels.update({c["topic"]: c for c in message["channels"]})
            return None
        if frame[0] != MESSAGE_DATA:
            return None
        sub, log_ns = struct.unpack_from("<IQ", frame, 1)
        return self._topics[sub], log_ns, bytes(frame[13:])


class LiveWatcher(threading.Thread):
    """Watches a live view that starts later: connects when it can, counts what comes.

    ``seen`` holds, per topic, the log time and payload of the first ``keep`` messages.
    Stops once every topic has ``keep`` messages, or after ``timeout`` seconds.
    """

    def __init__(self, url: str, topics: set[str], keep: int = 3, timeout: float = 120.0) -> None:
        super().__init__(name="live-watcher", daemon=True)
        self.url, self.topics, self.keep, self.timeout = url, topics, keep, timeout
        self.seen: dict[str, list[tuple[int, bytes]]] = {}
        self.error: str | None = None

    def run(self) -> None:
        deadline = time.monotonic() + self.timeout
        client = None
        while client is None and time.monotonic() < deadline:
            try:
                client = LiveClient(self.url, timeout=2.0)
            except OSError:
                time.sleep(0.2)  # not serving yet
        if client is None:
            self.error = f"no live view at {self.url} within {self.timeout} s"
            return
        with client:
            client.wait_for_channels(self.topics)
            client.subscribe(self.topics)
            while not self._done() and time.monotonic() < deadline:
                message = client.read(0.5)
                if message is not None and len(self.seen.setdefault(message[0], [])) < self.keep:
                    self.seen[message[0]].append((message[1], message[2]))

    def _done(self) -> bool:
        return all(len(self.seen.get(t, [])) >= self.keep for t in self.topics)
