"""A bench: a real ESC driver facing a simulated ESC node over one CAN wire.

Used by the hardware-in-the-loop tests and handy for trying a config by hand. The
driver's bus goes through a :class:`~sim_hal.esc.faults.FaultPlan` (unarmed until a
test arms it) and a small control loop keeps calling ``send`` like the firmware's
supervisor does, until :meth:`EscBench.stop_loop`.
"""

from __future__ import annotations

import threading
from typing import Literal

from drivers.esc.can_esc_bus import CanEscBus
from drivers.esc.can_link import BusOpener, CanLink, bus_opener
from drivers.esc.dronecan_bus import DroneCanEscBus
from drivers.esc.vesc_bus import VescEscBus
from hal.interfaces import DeviceHealth
from hal.types import WheelCommand
from rover_fw.config.schema import RoverConfig
from sim_hal.esc.dronecan_node import SimDroneCanEscNode
from sim_hal.esc.faults import FaultPlan, faulty_opener
from sim_hal.esc.netns import NetNamespace, NetnsError
from sim_hal.esc.node import SimEscNode, SimEscParams
from sim_hal.esc.vesc_node import SimVescNode

Protocol = Literal["dronecan", "vesc"]


class EscBench:
    """Driver of ``protocol`` plus its sim node on the wire ``opener`` opens."""

    def __init__(
        self,
        protocol: Protocol,
        opener: BusOpener,
        config: RoverConfig,
        params: SimEscParams | None = None,
        *,
        loop_rate_hz: float = 25.0,
    ) -> None:
        self.protocol = protocol
        self.config = config
        self.params = params if params is not None else SimEscParams.from_config(config)
        self.plan = FaultPlan()
        self.node: SimEscNode
        if protocol == "dronecan":
            self.node = SimDroneCanEscNode(opener, self.params)
        else:
            self.node = SimVescNode(opener, self.params, pole_pairs=config.esc.vesc_pole_pairs)
        self.node.start()
        link = CanLink(
            faulty_opener(opener, self.plan),
            DeviceHealth(),
            name=f"{protocol}-bench",
            retry_min_s=config.esc.bus_retry_min_s,
            retry_max_s=config.esc.bus_retry_max_s,
        )
        bus_type = DroneCanEscBus if protocol == "dronecan" else VescEscBus
        self.driver: CanEscBus = bus_type(link, config.esc, config.geometry)
        self._throttle: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
        self._loop_period = 1.0 / loop_rate_hz
        self._loop_stop = threading.Event()
        self._loop = threading.Thread(target=self._control_loop, name="bench-loop", daemon=True)
        self._loop.start()

    def drive(self, throttle: tuple[float, float, float, float]) -> None:
        """What the control loop sends from now on (rover-forward throttles)."""
        self._throttle = throttle

    def stop_loop(self) -> None:
        """The control loop dies: ``send`` is no longer called."""
        self._loop_stop.set()
        self._loop.join(timeout=2.0)

    def expected_motor_rpm(self, throttle: tuple[float, float, float, float]) -> dict[int, float]:
        """The setpoint each ESC id should get for ``throttle`` (ESC sign)."""
        esc, geometry = self.config.esc, self.config.geometry
        return {
            esc_id: value * direction * geometry.max_motor_rpm
            for esc_id, direction, value in zip(
                esc.wheel_ids, esc.wheel_direction, throttle, strict=True
            )
        }

    def close(self) -> None:
        self.stop_loop()
        self.driver.close()
        self.node.close()

    def __enter__(self) -> EscBench:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _control_loop(self) -> None:
        while not self._loop_stop.wait(self._loop_period):
            self.driver.send(WheelCommand(self._throttle))


Backend = Literal["virtual", "udp_multicast", "socketcan"]
BACKENDS: tuple[Backend, ...] = ("virtual", "udp_multicast", "socketcan")
#: The multicast group the udp wires use (python-can's IPv4 default); ports tell wires apart.
UDP_GROUP = "239.74.163.2"
UDP_BASE_PORT = 43200


class WireUnavailableError(RuntimeError):
    """This machine cannot provide the backend; the message is the skip reason."""


class Wires:
    """Fresh, mutually isolated CAN wires of one python-can backend.

    ``virtual``: a new in-process channel per wire. ``udp_multicast``: a new port
    on a private network namespace's loopback (never the host network).
    ``socketcan``: a new vcan device in that namespace, where the kernel has vcan.
    """

    def __init__(self, backend: Backend) -> None:
        if backend not in BACKENDS:
            raise ValueError(f"backend {backend!r} is not one of {', '.join(BACKENDS)}")
        self.backend = backend
        self.netns: NetNamespace | None = None
        self._count = 0

    def setup(self) -> Wires:
        """Make the namespace (and probe vcan) where the backend needs it."""
        if self.backend == "virtual":
            return self
        reason = NetNamespace.unavailable()
        if reason:
            raise WireUnavailableError(reason)
        self.netns = NetNamespace().create()
        if self.backend == "socketcan":
            try:
                self.netns.add_vcan("vcanprobe")
            except NetnsError as exc:
                self.close()
                raise WireUnavailableError("no vcan in this kernel") from exc
        return self

    def new(self) -> BusOpener:
        """An opener for a wire no other wire of this object shares."""
        self._count += 1
        n = self._count
        if self.backend == "virtual":
            return bus_opener("virtual", f"esc-wire-{id(self):x}-{n}")
        if self.netns is None:
            raise WireUnavailableError(f"{self.backend} wires need setup() first")
        if self.backend == "udp_multicast":
            return self.netns.opener("udp_multicast", UDP_GROUP, port=UDP_BASE_PORT + n, fd=False)
        return self.netns.opener("socketcan", self.netns.add_vcan(f"vcan{n}"))

    def close(self) -> None:
        if self.netns is not None:
            self.netns.delete()
            self.netns = None
