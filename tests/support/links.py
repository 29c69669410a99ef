"""Loopback links: a free UDP port, and how the FC driver reaches a simulated FC."""

from __future__ import annotations

import socket
from typing import Literal

from sim_hal.fc import SimFlightController

SimLink = Literal["udpin", "tcpin", "pty"]


def free_udp_port() -> int:
    """A loopback UDP port free right now, for a peer that must listen on a known port."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


def free_tcp_port() -> int:
    """A loopback TCP port free right now, for a server the test starts on a known port."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


def fc_driver_args(link: SimLink, sim: SimFlightController) -> dict[str, str | int]:
    """``MavlinkFlightController`` args that reach ``sim``, which serves ``link``."""
    if link == "pty":
        return {"transport": "serial", "device": str(sim.device), "baud": 921600}
    transport = "udpout" if link == "udpin" else "tcp"
    return {"transport": transport, "host": "127.0.0.1", "port": int(sim.port or 0)}
