"""MAVLink 2 signing: the key (64 hex digits inline, or a file holding them or 32 raw
bytes) and the check of each incoming signature.

MAVProxy's ``signing key PASSPHRASE`` uses SHA-256 of the passphrase as the
key; :func:`key_from_passphrase` gives the same bytes, so its hex digest is
what to configure for a MAVProxy ground station.
"""

from __future__ import annotations

import hashlib
import hmac
import re
import struct
from pathlib import Path
from typing import Any

KEY_BYTES = 32
_HEX = re.compile(r"[0-9a-fA-F]{64}")
#: The signature block ending a signed packet: link id, 48-bit timestamp, 48-bit signature.
SIGNATURE_BLOCK = 13
#: How far (10 us units: one minute, as pymavlink and the C library) a new stream's first
#: timestamp may lag ours.
NEW_STREAM_WINDOW = 6_000_000
#: Why a signed packet is refused, by the health counter that counts it.
REFUSALS = {
    "bad_signature": "wrong key or damaged packet",
    "replayed": "timestamp not after the stream's last (a replay, or a clock that went back)",
    "stale_timestamp": "a new stream more than a minute behind our timestamp",
}
_TIMESTAMP = struct.Struct("<IH")


class SigningKeyError(ValueError):
    """A configured key that is neither 64 hex digits nor a readable key file."""


def looks_like_hex_key(text: str) -> bool:
    return bool(_HEX.fullmatch(text))


def key_from_passphrase(passphrase: str) -> bytes:
    """The key MAVProxy derives from a passphrase (``signing setup``/``signing key``)."""
    return hashlib.sha256(passphrase.encode("ascii")).digest()


def load_key(setting: str) -> bytes:
    """Resolve the ``gcs.signing_key`` setting to the 32-byte secret."""
    if looks_like_hex_key(setting):
        return bytes.fromhex(setting)
    path = Path(setting).expanduser()
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise SigningKeyError(
            f"gcs.signing_key {setting!r} is not 64 hex digits and cannot be read as a key file: "
            f"{exc.strerror or exc}"
        ) from None
    text = raw.strip()
    if _HEX.fullmatch(text.decode("ascii", errors="replace")):
        return bytes.fromhex(text.decode("ascii"))
    if len(raw) == KEY_BYTES:
        return raw
    raise SigningKeyError(
        f"key file {path}: expected 64 hex digits or {KEY_BYTES} raw bytes, got {len(raw)} bytes"
    )


def check_signature(
    signing: Any, packet: bytes | bytearray, system: int, component: int
) -> str | None:
    """Why the signed ``packet`` from ``system``/``component`` is refused; None accepts it.

    ``signing`` is pymavlink's ``MAVLink_signing`` state (key, our timestamp, the newest
    timestamp per stream). Unlike pymavlink's own check, which moves the stream's
    timestamp before comparing the signature (so one forged packet with a far-future
    timestamp locks the real ground station out), nothing changes unless the signature
    is right; then the stream's timestamp must move forward.
    """
    if len(packet) < SIGNATURE_BLOCK:
        return "bad_signature"
    digest = hashlib.sha256(signing.secret_key + bytes(packet[:-6])).digest()[:6]
    if not hmac.compare_digest(digest, bytes(packet[-6:])):
        return "bad_signature"
    low, high = _TIMESTAMP.unpack(bytes(packet[-12:-6]))
    timestamp = low | high << 32
    stream = (packet[-SIGNATURE_BLOCK], system, component)
    last = signing.stream_timestamps.get(stream)
    if last is not None and timestamp <= last:
        return "replayed"
    if last is None and timestamp + NEW_STREAM_WINDOW < signing.timestamp:
        return "stale_timestamp"
    signing.stream_timestamps[stream] = timestamp
    signing.timestamp = max(signing.timestamp, timestamp)
    return None
