"""Opening a pymavlink connection from the parsed ``mavlink:`` device string."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from drivers.fc.mavlink2 import mavutil

NETWORK_TRANSPORTS = ("udpin", "udpout", "udp", "tcp", "tcpin")


def connection_string(args: Mapping[str, str | int]) -> tuple[str, int]:
    """pymavlink's device string and baud rate for the registry's ``mavlink:`` arguments."""
    transport = args.get("transport")
    if transport == "serial":
        return str(args["device"]), int(args["baud"])
    if transport in NETWORK_TRANSPORTS:
        return f"{transport}:{args['host']}:{args['port']}", 0
    raise ValueError(f"unknown MAVLink transport {transport!r} in {dict(args)}")


def open_connection(
    args: Mapping[str, str | int], source_system: int, source_component: int
) -> Any:
    """A ``mavutil`` connection (serial, UDP or TCP) speaking MAVLink 2 as us."""
    device, baud = connection_string(args)
    conn = mavutil.mavlink_connection(
        device,
        baud=baud or 115200,
        source_system=source_system,
        source_component=source_component,
        autoreconnect=False,
        retries=1,
    )
    conn.robust_parsing = True
    conn.mav.robust_parsing = True
    return conn
