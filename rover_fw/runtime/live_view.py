"""Live view: the recorder's channels served over the Foxglove WebSocket protocol.

Foxglove (or Lichtblick) connects to ``ws://HOST:PORT`` and sees the same channels as
the recording, as they are written. The server is the ``foxglove-sdk`` package's: it
keeps a bounded queue per client (``live_view.backlog`` messages) and drops a slow
client's oldest messages, so a slow or vanished client costs the rover nothing but the
copy into that queue. Publishing happens on the recorder's writer thread, never on the
control loop. The map and the scene are sent once; a client that subscribes later gets
the newest of each again (:data:`rover_fw.runtime.channels.topics.LATCHED`).
"""

from __future__ import annotations

import logging
import threading

import foxglove
from foxglove import Channel, Context, Schema
from foxglove.websocket import ChannelView, Client, ServerListener

from rover_fw.config.schema import LiveView as LiveViewSettings
from rover_fw.runtime.channels import Encoded, Profile
from rover_fw.runtime.channels.topics import LATCHED

log = logging.getLogger(__name__)


class LiveViewError(RuntimeError):
    """The server could not start (port in use, address not on this machine)."""


class LiveView(ServerListener):
    """One WebSocket server; :meth:`advertise` a profile, then :meth:`write` its messages."""

    def __init__(self, settings: LiveViewSettings, name: str = "rover-fw") -> None:
        self.settings = settings
        self._context = Context()  # its own, so nothing else in the process logs into it
        self._channels: dict[str, Channel] = {}
        self._latest: dict[str, tuple[bytes, int]] = {}
        self._resend: set[str] = set()
        self._lock = threading.Lock()
        self.sent = 0
        try:
            self._server = foxglove.start_server(
                name=name,
                host=settings.host,
                port=settings.port,
                context=self._context,
                server_listener=self,
                message_backlog_size=settings.backlog,
            )
        except Exception as exc:  # the SDK raises its own error types for bind failures
            raise LiveViewError(
                f"live view: cannot serve on {settings.host}:{settings.port}: {exc}"
            ) from exc
        log.info("live view: ws://%s:%d (Foxglove WebSocket)", settings.host, self.port)

    @property
    def port(self) -> int:
        """The bound port (the configured one, or the free one the OS chose for 0)."""
        return int(self._server.port)

    @property
    def url(self) -> str:
        return f"ws://{self.settings.host}:{self.port}"

    def advertise(self, profile: Profile) -> None:
        """Offer every channel of ``profile`` to clients."""
        for t in profile.topics.values():
            self._channels[t.topic] = Channel(
                t.topic,
                schema=Schema(name=t.schema_name, encoding=profile.schema_encoding, data=t.schema),
                message_encoding=profile.message_encoding,
                context=self._context,
            )

    def write(self, message: Encoded, log_ns: int) -> None:
        """Hand one message to the server's client queues; never blocks on a client."""
        channel = self._channels.get(message.topic)
        if channel is None:
            return
        if message.topic in LATCHED:
            with self._lock:
                self._latest[message.topic] = (message.data, log_ns)
        channel.log(message.data, log_time=log_ns)
        self.sent += 1

    def tick(self) -> None:
        """Send the newest latched messages again to whoever subscribed to them since."""
        with self._lock:
            due = [(t, self._latest[t]) for t in self._resend if t in self._latest]
            self._resend.clear()
        for topic, (data, log_ns) in due:
            self._channels[topic].log(data, log_time=log_ns)

    def on_subscribe(self, client: Client, channel: ChannelView) -> None:
        """Server callback (its thread): remember to resend a latched topic on the next tick."""
        if channel.topic in LATCHED:
            with self._lock:
                self._resend.add(channel.topic)

    def close(self, timeout: float = 2.0) -> None:
        """Stop serving. The SDK's stop waits for each client to take what it was sent, so a
        client that stopped reading would hold it: it gets ``timeout``, then is left behind."""
        for channel in self._channels.values():
            channel.close()
        stopper = threading.Thread(target=self._server.stop, name="live-view-stop", daemon=True)
        stopper.start()
        stopper.join(timeout)
        if stopper.is_alive():
            log.warning("live view: a client stopped reading; the server ends with the process")
