"""Parsing of device connection strings such as ``dronecan:socketcan:can0``.

The shape follows python-can's ``interface``/``channel`` pair and pymavlink's
connection strings: ``scheme:positional:...[?key=value&...]``. Options after
``?`` are kept as strings; each backend converts and validates the ones it reads.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from urllib.parse import parse_qsl


class DeviceStringError(ValueError):
    """A device string that names an unknown scheme or does not match its syntax."""


@dataclass(frozen=True)
class DeviceSpec:
    """A parsed device string: which kind of device, which backend, and its arguments."""

    kind: str
    scheme: str
    args: Mapping[str, str | int]
    options: Mapping[str, str] = field(default_factory=dict)
    text: str = ""

    def option(self, name: str, default: str | None = None) -> str | None:
        return self.options.get(name, default)

    def int_option(self, name: str, default: int) -> int:
        """An integer option, with an error naming the option and the string."""
        raw = self.options.get(name)
        if raw is None:
            return default
        try:
            return int(raw, 0)
        except ValueError:
            raise DeviceStringError(
                f"{self.text!r}: option {name}={raw!r} is not an integer"
            ) from None


def split_options(text: str) -> tuple[str, dict[str, str]]:
    """Split ``body?k=v&k2=v2`` into the body and an option dict."""
    body, sep, query = text.partition("?")
    if not sep:
        return body, {}
    try:
        pairs = parse_qsl(query, keep_blank_values=False, strict_parsing=True)
    except ValueError:
        raise DeviceStringError(
            f"{text!r}: options after '?' are malformed; expected key=value pairs joined by '&'"
        ) from None
    options: dict[str, str] = {}
    for key, value in pairs:
        if key in options:
            raise DeviceStringError(f"{text!r}: option {key!r} given twice")
        options[key] = value
    return body, options
