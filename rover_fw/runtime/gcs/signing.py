"""The MAVLink 2 signing key: 64 hex digits inline, or a file holding them or 32 raw bytes.

MAVProxy's ``signing key PASSPHRASE`` uses SHA-256 of the passphrase as the
key; :func:`key_from_passphrase` gives the same bytes, so its hex digest is
what to configure for a MAVProxy ground station.
"""

from __future__ import annotations

import hashlib
import re
from pathlib import Path

KEY_BYTES = 32
_HEX = re.compile(r"[0-9a-fA-F]{64}")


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
