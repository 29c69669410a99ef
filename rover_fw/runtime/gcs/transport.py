"""A MAVLink 2 connection that counts what it cannot use instead of raising.

pymavlink's ``mavutil`` opens the socket or port from the connection string;
the codec is our own ``dialects.v20.ardupilotmega.MAVLink`` so the protocol
version never depends on pymavlink's ``MAVLINK20`` environment switch. Each UDP
datagram is parsed on its own: bytes a datagram leaves unfinished are a
truncated packet, never the prefix of the next one. Used by both ends: the
rover's :class:`~rover_fw.runtime.gcs.link.GcsLink` and the teleop client.

Signatures are checked by :func:`~rover_fw.runtime.gcs.signing.check_signature`, not
pymavlink's. With ``allowed_peers`` a UDP endpoint takes datagrams only from those
addresses: any other is dropped unread, so pymavlink never learns its address and
it gets no telemetry either.
"""

from __future__ import annotations

import select
import socket
from collections.abc import Collection

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from hal.interfaces import DeviceHealth
from rover_fw.config.gcs_endpoint import Endpoint
from rover_fw.runtime.gcs.signing import REFUSALS, check_signature

MAX_READS_PER_POLL = 256  # bounds one receive pass so the caller's sending never starves
UDP_MAX_DATAGRAM = 65535
ERROR_COUNTERS = (
    "malformed",
    "truncated",
    *REFUSALS,
    "unsigned_rejected",
    "unknown_message",
    "unauthorized_peer",
    "unauthorized_system",  # counted by the link, which knows the configured ids
)


def peer_allowed(address: tuple[str, int], allowed: Collection[str]) -> bool:
    """Whether a datagram from ``address`` may be read: ``allowed`` holds ``IP`` or ``IP:PORT``."""
    host, port = address[0], address[1]
    return any(entry in (host, f"{host}:{port}") for entry in allowed)


class _Codec(mavlink.MAVLink):
    """pymavlink's codec with :func:`check_signature` in place of its own, refusals counted."""

    def __init__(self, system_id: int, component_id: int, health: DeviceHealth) -> None:
        super().__init__(None, system_id, component_id)
        self.health = health

    def check_signature(self, msgbuf: bytearray, srcSystem: int, srcComponent: int) -> bool:  # noqa: N803
        refused = check_signature(self.signing, msgbuf, srcSystem, srcComponent)
        if refused is not None:
            self.health.error(
                refused, f"signed packet from {srcSystem}/{srcComponent}: {REFUSALS[refused]}"
            )
        return refused is None


class MavlinkTransport:
    """Send and receive MAVLink 2 on one endpoint; faults go to ``health``."""

    def __init__(
        self,
        endpoint: Endpoint,
        system_id: int,
        component_id: int,
        health: DeviceHealth,
        *,
        key: bytes | None = None,
        link_id: int = 0,
        allowed_peers: Collection[str] = (),
    ) -> None:
        if allowed_peers and not endpoint.datagram:
            raise ValueError(f"{endpoint.text}: allowed peers apply to udpin/udpout endpoints only")
        self.endpoint = endpoint
        self.health = health
        self.allowed_peers = tuple(allowed_peers)
        self.system_id = system_id
        self.component_id = component_id
        kwargs = {"baud": endpoint.baud} if endpoint.kind == "serial" else {}
        self._conn = mavutil.mavlink_connection(
            endpoint.pymavlink(),
            source_system=system_id,
            source_component=component_id,
            **kwargs,
        )
        self.mav = mavlink.MAVLink(self._conn, system_id, component_id)
        self._conn.mav = self.mav
        self.signed = key is not None
        if key is not None:
            self._conn.setup_signing(
                key, sign_outgoing=True, allow_unsigned_callback=_refuse_unsigned, link_id=link_id
            )
        self._parser = self._new_parser()

    def fileno(self) -> int:
        return int(self._conn.fd)

    def close(self) -> None:
        self._conn.close()

    def local_address(self) -> tuple[str, int]:
        """The bound socket address (for ``udpin:127.0.0.1:0`` in tests)."""
        port = getattr(self._conn, "port", None)
        if port is None or not hasattr(port, "getsockname"):
            raise RuntimeError(f"{self.endpoint.text}: not a socket endpoint")
        host, number = port.getsockname()[:2]
        return str(host), int(number)

    def send(self, msg: mavlink.MAVLink_message) -> bool:
        try:
            self.mav.send(msg)
        except OSError as exc:
            self.health.error("tx_error", f"{self.endpoint.text}: send failed: {exc}")
            return False
        self.health.count("tx_messages")
        return True

    def error_count(self) -> int:
        """Everything received and thrown away (SYS_STATUS errors_comm)."""
        counts = self.health.snapshot()
        return sum(counts.get(name, 0) for name in ERROR_COUNTERS)

    def receive(self, timeout: float) -> list[mavlink.MAVLink_message]:
        """Wait up to ``timeout`` s, then read what is there; only usable messages come back."""
        try:
            ready, _, _ = select.select([self._conn.fd], [], [], timeout)
        except (OSError, ValueError) as exc:
            self.health.error("io_error", f"{self.endpoint.text}: select failed: {exc}")
            return []
        if not ready:
            return []
        out: list[mavlink.MAVLink_message] = []
        for _ in range(MAX_READS_PER_POLL):
            try:
                if self.allowed_peers and not self._next_peer_allowed():
                    continue
                data = self._conn.recv()
            except OSError as exc:
                self.health.error("io_error", f"{self.endpoint.text}: receive failed: {exc}")
                break
            if not data:
                break
            self.health.count("rx_datagrams")
            out.extend(self.feed(bytes(data) if not isinstance(data, bytes) else data))
            if not self.endpoint.datagram:
                break
        return out

    def _next_peer_allowed(self) -> bool:
        """Peek at the next datagram's sender; one from a peer not allowed is dropped unread.

        True also when nothing is waiting, so the read that follows ends the pass.
        """
        port: socket.socket = self._conn.port
        try:
            _, sender = port.recvfrom(1, socket.MSG_PEEK)
        except (BlockingIOError, ConnectionRefusedError):  # pymavlink's read handles both
            return True
        if peer_allowed(sender, self.allowed_peers):
            return True
        port.recvfrom(UDP_MAX_DATAGRAM)
        self.health.error("unauthorized_peer", f"datagram from {sender[0]}:{sender[1]} dropped")
        return False

    def feed(self, data: bytes) -> list[mavlink.MAVLink_message]:
        """Parse one read; counts garbage, truncation and signature refusals."""
        signing = self.mav.signing
        bad_sig, rejected = signing.badsig_count, signing.reject_count
        try:
            msgs = self._parser.parse_buffer(data) or []
        except Exception as exc:  # pymavlink raises more than MAVError on hostile input
            self.health.error("malformed", f"unparseable packet ({len(data)} bytes): {exc}")
            self._parser = self._new_parser()
            msgs = []
        if self.endpoint.datagram and self._parser.buf_len() > 0:
            self.health.error("truncated", f"datagram ended inside a packet ({len(data)} bytes)")
            self._parser = self._new_parser()
        new_bad = signing.badsig_count - bad_sig  # counted by reason in _Codec
        new_unsigned = signing.reject_count - rejected - new_bad
        if new_unsigned > 0:
            self.health.error("unsigned_rejected", f"{new_unsigned} unsigned packet(s) refused")
        good: list[mavlink.MAVLink_message] = []
        for msg in msgs:
            kind = msg.get_type()
            if kind == "BAD_DATA":
                if "signature" not in str(msg.reason).lower():  # signatures counted above
                    self.health.error("malformed", f"bad packet: {msg.reason}")
            elif kind.startswith("UNKNOWN_"):
                self.health.error("unknown_message", f"message id not in the dialect: {kind}")
            else:
                self.health.count("rx_messages")
                good.append(msg)
        return good

    def _new_parser(self) -> mavlink.MAVLink:
        parser = _Codec(self.system_id, self.component_id, self.health)
        parser.robust_parsing = True
        parser.signing = self.mav.signing  # shared: one replay window, one timestamp
        return parser


def _refuse_unsigned(_mav: mavlink.MAVLink, _msg_id: int) -> bool:
    """With a key set nothing unsigned gets in (pymavlink counts each refusal)."""
    return False
