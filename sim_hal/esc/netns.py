"""Private network namespaces for cross-process CAN over ``udp_multicast`` (and vcan).

python-can's ``udp_multicast`` bus sends real IP multicast; in the host namespace
it would leave through the default interface. So tests (and the sim node CLI)
use it only inside a namespace made for the purpose: loopback up, multicast on,
``224.0.0.0/4`` routed to ``lo``, nothing else. :meth:`NetNamespace.opener` opens a
bus with the calling thread switched into the namespace (``setns``) and back, so
the socket lives there while the process stays where it was; ``exec_argv`` runs
another process inside it (``ip netns exec``). Needs root, like ``ip netns``.
"""

from __future__ import annotations

import contextlib
import ctypes
import itertools
import os
import shutil
import socket
import subprocess
from collections.abc import Iterator
from pathlib import Path

import can

from drivers.esc.can_link import BusOpener

CLONE_NEWNET = 0x40000000
_NETNS_DIR = Path("/run/netns")
_counter = itertools.count()


class NetnsError(RuntimeError):
    """A namespace could not be made or entered; the message says which step failed."""


def _ns_inode(path: str) -> int:
    return os.stat(path).st_ino


def isolated_network() -> bool:
    """True when this thread's namespace has no interface but loopback (and vcan).

    Only then can multicast not leave the machine; PID 1's namespace is often not
    readable here, so the interfaces themselves are what is checked.
    """
    try:
        names = [name for _, name in socket.if_nameindex()]
    except OSError:
        return False
    return all(name == "lo" or name.startswith("vcan") for name in names)


def _setns(fd: int) -> None:
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.setns(fd, CLONE_NEWNET) != 0:
        err = ctypes.get_errno()
        raise NetnsError(f"setns failed: {os.strerror(err)}")


def _run(argv: list[str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run(argv, capture_output=True, text=True, timeout=10, check=False)


class NetNamespace:
    """One namespace with multicast on loopback; delete it with :meth:`delete` (or ``with``)."""

    def __init__(self, name: str | None = None) -> None:
        self.name = name or f"roverfw-esc-{os.getpid()}-{next(_counter)}"
        self.created = False

    @staticmethod
    def unavailable() -> str | None:
        """Why namespaces cannot be made here, or None when they can."""
        if shutil.which("ip") is None:
            return "the ip tool (iproute2) is not installed"
        if os.geteuid() != 0:
            return "network namespaces need root"
        return None

    def create(self) -> NetNamespace:
        steps = [
            ["ip", "netns", "add", self.name],
            ["ip", "-n", self.name, "link", "set", "lo", "up"],
            ["ip", "-n", self.name, "link", "set", "lo", "multicast", "on"],
            ["ip", "-n", self.name, "route", "add", "224.0.0.0/4", "dev", "lo"],
        ]
        for argv in steps:
            done = _run(argv)
            if done.returncode != 0:
                if self.created or argv[2] != "add":
                    self.delete()
                raise NetnsError(f"{' '.join(argv)} failed: {done.stderr.strip()}")
            self.created = True
        return self

    def add_vcan(self, name: str = "vcan0") -> str:
        """Create and bring up a vcan device inside; NetnsError when the kernel has no vcan."""
        for argv in (
            ["ip", "-n", self.name, "link", "add", "dev", name, "type", "vcan"],
            ["ip", "-n", self.name, "link", "set", name, "up"],
        ):
            done = _run(argv)
            if done.returncode != 0:
                raise NetnsError(f"{' '.join(argv)} failed: {done.stderr.strip()}")
        return name

    def delete(self) -> None:
        if self.created:
            _run(["ip", "netns", "del", self.name])
            self.created = False

    def __enter__(self) -> NetNamespace:
        return self.create()

    def __exit__(self, *exc: object) -> None:
        self.delete()

    @contextlib.contextmanager
    def entered(self) -> Iterator[None]:
        """Run the body with this thread inside the namespace, then switch back."""
        if not self.created:
            raise NetnsError(f"namespace {self.name} was not created")
        home = os.open("/proc/thread-self/ns/net", os.O_RDONLY)
        target = os.open(_NETNS_DIR / self.name, os.O_RDONLY)
        try:
            _setns(target)
            try:
                if _ns_inode("/proc/thread-self/ns/net") != os.fstat(target).st_ino:
                    raise NetnsError(f"thread did not enter namespace {self.name}")
                yield
            finally:
                _setns(home)
        finally:
            os.close(target)
            os.close(home)

    def opener(self, interface: str, channel: str, **kwargs: object) -> BusOpener:
        """A python-can opener whose buses' sockets are made inside this namespace."""

        def open_bus() -> can.BusABC:
            with self.entered():
                if not isolated_network():
                    raise NetnsError(f"namespace {self.name} has interfaces besides loopback")
                return can.Bus(interface=interface, channel=channel, **kwargs)

        return open_bus

    def exec_argv(self, argv: list[str]) -> list[str]:
        """``argv`` prefixed to run inside the namespace."""
        return ["ip", "netns", "exec", self.name, *argv]
