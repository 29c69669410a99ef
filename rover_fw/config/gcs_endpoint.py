"""GCS endpoint strings: a checked subset of pymavlink's connection strings.

Parsed here without importing pymavlink so ``rover-fw config check`` can
reject a typo before anything opens a socket.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

EndpointKind = Literal["udpin", "udpout", "tcp", "tcpin", "serial"]
NETWORK_KINDS: tuple[EndpointKind, ...] = ("udpin", "udpout", "tcp", "tcpin")
SYNTAX = "{udpin|udpout|tcp|tcpin}:HOST:PORT or serial:DEVICE:BAUD"


class EndpointError(ValueError):
    """An endpoint string that does not match :data:`SYNTAX`."""


@dataclass(frozen=True)
class Endpoint:
    """One parsed endpoint; ``datagram`` says whether each read is a whole packet set."""

    kind: EndpointKind
    address: str  # HOST:PORT for network kinds, the device path for serial
    baud: int = 0
    text: str = ""

    @property
    def datagram(self) -> bool:
        return self.kind in ("udpin", "udpout")

    @property
    def listens(self) -> bool:
        """True when the peer must talk first (we learn its address from its packets)."""
        return self.kind in ("udpin", "tcpin")

    def pymavlink(self) -> str:
        """The string handed to ``mavutil.mavlink_connection``."""
        return self.address if self.kind == "serial" else f"{self.kind}:{self.address}"


def _port(text: str, raw: str, listening: bool) -> int:
    """1..65535; a listening endpoint may also take 0 (any free port, as tests do)."""
    low = 0 if listening else 1
    if not raw.isdigit() or not low <= int(raw) < 65536:
        raise EndpointError(
            f"{text!r}: port {raw!r} is not a number in {low}..65535; expected {SYNTAX}"
        )
    return int(raw)


def parse_endpoint(text: str) -> Endpoint:
    """Parse ``text``; the error names what is wrong and the accepted forms."""
    kind, sep, rest = text.partition(":")
    if not sep or not rest:
        raise EndpointError(f"{text!r}: missing ':'; expected {SYNTAX}")
    if kind == "serial":
        device, sep, baud = rest.rpartition(":")
        if not sep or not device or not baud.isdigit() or int(baud) <= 0:
            raise EndpointError(f"{text!r}: serial needs DEVICE:BAUD; expected {SYNTAX}")
        return Endpoint("serial", device, int(baud), text)
    if kind not in NETWORK_KINDS:
        raise EndpointError(
            f"{text!r}: {kind!r} is not one of {', '.join((*NETWORK_KINDS, 'serial'))}; "
            f"expected {SYNTAX}"
        )
    host, sep, port = rest.rpartition(":")
    if not sep or not host:
        raise EndpointError(f"{text!r}: missing HOST:PORT; expected {SYNTAX}")
    _port(text, port, kind in ("udpin", "tcpin"))
    return Endpoint(kind, f"{host}:{port}", 0, text)  # type: ignore[arg-type]
