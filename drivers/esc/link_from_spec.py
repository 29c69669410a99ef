"""Turn an ESC device string and the ``esc`` config section into a supervised CAN link."""

from __future__ import annotations

from collections.abc import Iterable

from drivers.esc.can_link import BusOpener, CanLink, bus_opener
from hal.devicestring import DeviceSpec, DeviceStringError
from hal.interfaces import DeviceHealth
from hal.settings import Esc

#: Options every CAN ESC string accepts, besides the backend's own.
COMMON_OPTIONS = ("port",)


def check_options(spec: DeviceSpec, own: Iterable[str]) -> None:
    """Reject options the backend does not read, naming the accepted ones."""
    accepted = (*COMMON_OPTIONS, *own)
    unknown = sorted(set(spec.options) - set(accepted))
    if unknown:
        raise DeviceStringError(
            f"{spec.text!r}: unknown option(s) {', '.join(unknown)}; "
            f"{spec.scheme} accepts {', '.join(accepted)}"
        )


def opener_from_spec(spec: DeviceSpec) -> BusOpener:
    """The python-can opener for ``interface``/``channel`` (``?port=`` for udp_multicast)."""
    interface = str(spec.args["interface"])
    channel = str(spec.args["channel"])
    kwargs: dict[str, object] = {}
    if "port" in spec.options:
        if interface != "udp_multicast":
            raise DeviceStringError(f"{spec.text!r}: option port only applies to udp_multicast")
        port = spec.int_option("port", 43113)
        if not 0 < port < 65536:
            raise DeviceStringError(f"{spec.text!r}: port {port} is not in 1..65535")
        kwargs["port"] = port
    if interface == "udp_multicast":
        kwargs["fd"] = False  # classic CAN frames only, as on the rover's bus
    return bus_opener(interface, channel, **kwargs)


def link_from_spec(spec: DeviceSpec, esc: Esc, name: str) -> CanLink:
    """Open (or start retrying) the bus named by ``spec`` with the config's backoff."""
    return CanLink(
        opener_from_spec(spec),
        DeviceHealth(),
        name=f"{name} {spec.args['interface']}:{spec.args['channel']}",
        retry_min_s=esc.bus_retry_min_s,
        retry_max_s=esc.bus_retry_max_s,
    )
