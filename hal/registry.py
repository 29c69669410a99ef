"""Registry of device schemes: from a config string to a device.

Like python-can's ``BACKENDS`` table, each scheme names its backend as a
``module:Class`` string that is imported only when a device is built, so
``hal`` never imports a backend and a rover without the simulation extras
still parses every string.
"""

from __future__ import annotations

import importlib
import re
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

from hal.devicestring import DeviceSpec, DeviceStringError, split_options

KINDS = ("esc", "fc", "camera", "lidar", "clock")
CAN_INTERFACES = ("socketcan", "virtual", "udp_multicast")
MAVLINK_NETWORK = ("udpin", "udpout", "udp", "tcp", "tcpin")

Parser = Callable[[str, str], dict[str, str | int]]


@dataclass(frozen=True)
class Scheme:
    """One accepted string shape and the backend that serves it."""

    kind: str
    name: str
    syntax: str
    example: str
    parse: Parser
    backend: str  # "package.module:Class"; the class has ``from_spec(spec, **context)``


class BackendUnavailableError(RuntimeError):
    """The scheme is known but its backend cannot be imported on this install."""


def _fail(text: str, syntax: str, why: str) -> DeviceStringError:
    return DeviceStringError(f"{text!r}: {why}; expected {syntax}")


def _parse_can(text: str, rest: str, syntax: str) -> dict[str, str | int]:
    interface, sep, channel = rest.partition(":")
    if not sep or not channel:
        raise _fail(text, syntax, "missing CAN channel")
    if interface not in CAN_INTERFACES:
        raise _fail(
            text, syntax, f"CAN interface {interface!r} is not one of {', '.join(CAN_INTERFACES)}"
        )
    return {"interface": interface, "channel": channel}


def _parse_port(text: str, raw: str, syntax: str, what: str) -> int:
    if not raw.isdigit() or not 0 < int(raw) < 65536:
        raise _fail(text, syntax, f"{what} {raw!r} is not a number in 1..65535")
    return int(raw)


def _parse_mavlink(text: str, rest: str) -> dict[str, str | int]:
    syntax = MAVLINK_SYNTAX
    head, sep, tail = rest.partition(":")
    if head in MAVLINK_NETWORK:
        host, sep2, port = tail.rpartition(":")
        if not sep2 or not host:
            raise _fail(text, syntax, f"{head} needs HOST:PORT")
        return {
            "transport": head,
            "host": host.strip("[]"),
            "port": _parse_port(text, port, syntax, "port"),
        }
    device, sep, baud = rest.rpartition(":")
    if not sep or not device:
        raise _fail(text, syntax, "a serial link needs DEVICE:BAUD")
    if not (device.startswith("/") or re.fullmatch(r"COM\d+", device)):
        raise _fail(
            text, syntax, f"{device!r} is neither a network transport nor a serial device path"
        )
    if not baud.isdigit() or int(baud) <= 0:
        raise _fail(text, syntax, f"baud rate {baud!r} is not a positive integer")
    return {"transport": "serial", "device": device, "baud": int(baud)}


def _parse_genicam(text: str, rest: str) -> dict[str, str | int]:
    if not rest.endswith(".cti"):
        raise _fail(text, GENICAM_SYNTAX, f"{rest!r} is not a GenTL producer (.cti) file")
    return {"producer": rest}


def _parse_opencv(text: str, rest: str) -> dict[str, str | int]:
    if not rest:
        raise _fail(text, OPENCV_SYNTAX, "missing source")
    if rest.startswith("gst:"):
        if not rest[4:].strip():
            raise _fail(text, OPENCV_SYNTAX, "empty GStreamer pipeline")
        return {"source": rest[4:], "api": "gstreamer"}
    if rest.isdigit():
        return {"source": int(rest), "api": "device"}
    if rest.startswith("/dev/"):
        return {"source": rest, "api": "device"}
    return {"source": rest, "api": "file"}


def _parse_lds2d(text: str, rest: str) -> dict[str, str | int]:
    parts = rest.split(":")
    if len(parts) not in (2, 3) or not all(parts):
        raise _fail(text, LDS2D_SYNTAX, "expected a model and a serial port")
    args: dict[str, str | int] = {"model": parts[0], "port": parts[1]}
    if len(parts) == 3:
        if not parts[2].isdigit():
            raise _fail(text, LDS2D_SYNTAX, f"baud rate {parts[2]!r} is not an integer")
        args["baud"] = int(parts[2])
    return args


def _parse_nothing(syntax: str) -> Parser:
    def parse(text: str, rest: str) -> dict[str, str | int]:
        if rest:
            raise _fail(text, syntax, f"unexpected {rest!r}")
        return {}

    return parse


def _parse_word(syntax: str, field: str) -> Parser:
    def parse(text: str, rest: str) -> dict[str, str | int]:
        if not rest:
            raise _fail(text, syntax, f"missing {field}")
        return {field: rest}

    return parse


MAVLINK_SYNTAX = "mavlink:{udpin|udpout|udp|tcp|tcpin}:HOST:PORT or mavlink:DEVICE:BAUD"
GENICAM_SYNTAX = "genicam:PRODUCER.cti[?serial=SN]"
OPENCV_SYNTAX = "opencv:{INDEX|/dev/videoN|FILE|gst:PIPELINE}"
LDS2D_SYNTAX = "lds2d:MODEL:PORT[:BAUD]"
DRONECAN_SYNTAX = "dronecan:{socketcan|virtual|udp_multicast}:CHANNEL[?node_id=N]"
VESC_SYNTAX = "vesc:{socketcan|virtual|udp_multicast}:CHANNEL[?ids=1,2,3,4]"

_SCHEMES: dict[tuple[str, str], Scheme] = {}


def register(scheme: Scheme) -> None:
    """Add or replace a scheme; used by the built-in table and by tests or plugins."""
    if scheme.kind not in KINDS:
        raise ValueError(f"unknown device kind {scheme.kind!r}; kinds are {', '.join(KINDS)}")
    _SCHEMES[(scheme.kind, scheme.name)] = scheme


def unregister(kind: str, name: str) -> None:
    _SCHEMES.pop((kind, name), None)


def schemes(kind: str | None = None) -> list[Scheme]:
    return [s for (k, _), s in sorted(_SCHEMES.items()) if kind is None or k == kind]


def accepted(kind: str) -> str:
    """Human list of the accepted syntaxes for ``kind``, for error messages."""
    return "; ".join(s.syntax for s in schemes(kind))


def parse_device(kind: str, text: str) -> DeviceSpec:
    """Parse ``text`` as a ``kind`` device string or raise :class:`DeviceStringError`."""
    if kind not in KINDS:
        raise DeviceStringError(f"unknown device kind {kind!r}; kinds are {', '.join(KINDS)}")
    if not isinstance(text, str) or not text.strip():
        raise DeviceStringError(f"empty {kind} device string; accepted: {accepted(kind)}")
    body, options = split_options(text.strip())
    name, _, rest = body.partition(":")
    scheme = _SCHEMES.get((kind, name))
    if scheme is None:
        raise DeviceStringError(
            f"{text!r}: unknown {kind} scheme {name!r}; accepted: {accepted(kind)}"
        )
    args = scheme.parse(text, rest)
    return DeviceSpec(kind=kind, scheme=name, args=args, options=options, text=text)


def resolve_backend(scheme: Scheme) -> Any:
    """Import the backend class of ``scheme``; a clear error when its extra is missing."""
    module_name, _, attr = scheme.backend.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise BackendUnavailableError(
            f"{scheme.kind} scheme {scheme.name!r} needs {module_name} which failed to import: "
            f"{exc}"
        ) from exc
    try:
        return getattr(module, attr)
    except AttributeError:
        raise BackendUnavailableError(f"{scheme.backend} does not exist") from None


def build_device(kind: str, text: str, **context: Any) -> Any:
    """Parse ``text`` and construct its backend with ``from_spec(spec, **context)``."""
    spec = parse_device(kind, text)
    backend = resolve_backend(_SCHEMES[(kind, spec.scheme)])
    return backend.from_spec(spec, **context)


def _builtin() -> Iterable[Scheme]:
    yield Scheme(
        "esc",
        "dronecan",
        DRONECAN_SYNTAX,
        "dronecan:socketcan:can0",
        lambda t, r: _parse_can(t, r, DRONECAN_SYNTAX),
        "drivers.esc.dronecan_bus:DroneCanEscBus",
    )
    yield Scheme(
        "esc",
        "vesc",
        VESC_SYNTAX,
        "vesc:virtual:bus0",
        lambda t, r: _parse_can(t, r, VESC_SYNTAX),
        "drivers.esc.vesc_bus:VescEscBus",
    )
    yield Scheme(
        "fc",
        "mavlink",
        MAVLINK_SYNTAX,
        "mavlink:udpin:127.0.0.1:14550",
        _parse_mavlink,
        "drivers.fc.mavlink_fc:MavlinkFlightController",
    )
    yield Scheme(
        "camera",
        "genicam",
        GENICAM_SYNTAX,
        "genicam:/opt/spinnaker/lib/spinnaker-gentl/Spinnaker_GenTL.cti",
        _parse_genicam,
        "drivers.camera.genicam_camera:GenicamCamera",
    )
    yield Scheme(
        "camera",
        "opencv",
        OPENCV_SYNTAX,
        "opencv:/dev/video0",
        _parse_opencv,
        "drivers.camera.opencv_camera:OpenCvCamera",
    )
    yield Scheme(
        "lidar",
        "lds2d",
        LDS2D_SYNTAX,
        "lds2d:LD06:/dev/ttyUSB0",
        _parse_lds2d,
        "drivers.lidar.lds2d_lidar:Lds2dLidar",
    )
    yield Scheme(
        "clock",
        "system",
        "system",
        "system",
        _parse_nothing("system"),
        "drivers.clock:SystemClock",
    )
    yield Scheme(
        "camera",
        "sim",
        "sim:NAME",
        "sim:front",
        _parse_word("sim:NAME", "name"),
        "sim_hal.camera:SimCamera",
    )
    yield Scheme("clock", "sim", "sim", "sim", _parse_nothing("sim"), "sim_hal.clock:SimClock")
    # the lockstep rig's in-process devices (sim_hal/direct): no wire, stepped by its loop
    for kind, backend in (
        ("esc", "sim_hal.direct.esc:DirectEscBus"),
        ("fc", "sim_hal.direct.fc:DirectFlightController"),
        ("lidar", "sim_hal.direct.lidar:DirectLidar"),
    ):
        yield Scheme(kind, "sim", "sim", "sim", _parse_nothing("sim"), backend)


for _scheme in _builtin():
    register(_scheme)
