"""DroneCAN ESC backend: ``esc.RawCommand`` out at a fixed rate, ``esc.Status`` in.

One RawCommand per tick carries all four wheels: slot ``esc.wheel_ids[w]`` holds
wheel ``w``'s throttle x direction scaled to -8191..8191. Each ESC's ``esc.Status``
(matched by ``esc_index``) becomes that wheel's :class:`~hal.types.EscTelemetry`:
rpm signed rover-forward, voltage, current, temperature converted from Kelvin,
the ESC's own error count. Our node broadcasts ``uavcan.protocol.NodeStatus``
(OPERATIONAL) once a second, as DroneCAN requires of every node.
"""

from __future__ import annotations

import time
from typing import Any

import dronecan
from dronecan import get_dronecan_data_type
from dronecan.node import Node

from drivers.esc.can_esc_bus import CanEscBus
from drivers.esc.can_link import CanLink
from drivers.esc.dronecan_link import CountingTransferManager, LinkDriver
from drivers.esc.link_from_spec import check_options, link_from_spec
from hal.devicestring import DeviceSpec, DeviceStringError
from hal.interfaces import Clock
from hal.settings import DeviceSettings, Esc, Geometry
from hal.types import EscTelemetry

RAW_COMMAND_MAX = 8191
#: RawCommand holds at most 20 ESC slots (DSDL ``int14[<=20] cmd``).
RAW_COMMAND_SLOTS = 20
#: Transfer priority of the command (0 highest .. 31 lowest); ESC setpoints go first.
COMMAND_PRIORITY = 8
KELVIN_OFFSET = 273.15
NODE_STATUS_INTERVAL_S = 1.0


def _types() -> Any:
    return dronecan.uavcan.equipment.esc


def throttle_to_raw(throttle: float) -> int:
    """Throttle in [-1, 1] to a RawCommand value, clamped to -8191..8191."""
    return max(-RAW_COMMAND_MAX, min(RAW_COMMAND_MAX, round(throttle * RAW_COMMAND_MAX)))


class DroneCanEscBus(CanEscBus):
    """Four wheel ESCs on DroneCAN; build with :meth:`from_spec` from ``dronecan:IFACE:CH``."""

    def __init__(
        self,
        link: CanLink,
        esc: Esc,
        geometry: Geometry,
        clock: Clock | None = None,
        *,
        node_id: int | None = None,
        name: str = "dronecan-esc",
    ) -> None:
        bad = [i for i in esc.wheel_ids if not 0 <= i < RAW_COMMAND_SLOTS]
        if bad:
            link.close()
            raise ValueError(
                f"esc.wheel_ids {esc.wheel_ids}: DroneCAN ESC indices must be in "
                f"0..{RAW_COMMAND_SLOTS - 1}, got {bad}"
            )
        node_id = esc.node_id if node_id is None else node_id
        if not 1 <= node_id <= 127:
            link.close()
            raise ValueError(f"DroneCAN node id {node_id} is not in 1..127")
        super().__init__(link, esc, geometry, clock, name=name)
        self.node_id = node_id
        self._wheel_of = {esc_index: wheel for wheel, esc_index in enumerate(esc.wheel_ids)}
        self._slots = max(esc.wheel_ids) + 1
        self._driver = LinkDriver(link, self.health)
        operational = dronecan.uavcan.protocol.NodeStatus().MODE_OPERATIONAL
        self._node = Node(
            self._driver,
            node_id=node_id,
            node_status_interval=NODE_STATUS_INTERVAL_S,
            mode=operational,
        )
        self._node.node_info.name = "rover_fw.esc_bus"
        #: the node's reassembly: its open transfers are frames still waiting for their end
        self.transfers = CountingTransferManager.install(self._node, self.health)
        self._node.add_handler(_types().Status, self._on_status)
        self._node.add_transfer_hook(self._on_transfer)
        self._start()

    @classmethod
    def from_spec(
        cls,
        spec: DeviceSpec,
        config: DeviceSettings | None = None,
        clock: Clock | None = None,
        **_: object,
    ) -> DroneCanEscBus:
        """``dronecan:{socketcan|virtual|udp_multicast}:CHANNEL[?node_id=N&port=P]``."""
        config = config if config is not None else DeviceSettings()
        check_options(spec, ("node_id",))
        node_id = spec.int_option("node_id", config.esc.node_id)
        if not 1 <= node_id <= 127:
            raise DeviceStringError(f"{spec.text!r}: node_id {node_id} is not in 1..127")
        link = link_from_spec(spec, config.esc, "dronecan-esc")
        return cls(link, config.esc, config.geometry, clock, node_id=node_id)

    def raw_command(self, throttle: tuple[float, float, float, float]) -> list[int]:
        """The RawCommand ``cmd`` array for rover-forward throttles."""
        cmd = [0] * self._slots
        for wheel, value in enumerate(throttle):
            cmd[self.esc.wheel_ids[wheel]] = throttle_to_raw(
                value * self.esc.wheel_direction[wheel]
            )
        return cmd

    def _transmit(self, throttle: tuple[float, float, float, float]) -> None:
        message = _types().RawCommand(cmd=self.raw_command(throttle))
        self._node.broadcast(message, priority=COMMAND_PRIORITY)

    def _service(self, deadline: float) -> None:
        self._driver.wait(max(0.0, deadline - time.monotonic()))
        self._driver.begin_spin()
        try:
            self._node.spin(0)
        except Exception as exc:  # TransferError (CRC, toggle, unknown type) or a bad payload
            self.health.error("bad_transfer", f"{self.name}: {exc}")

    def _on_transfer(self, transfer: Any) -> None:
        """Count valid DroneCAN traffic an ESC bus does not use (as VESC's ``vesc_other``)."""
        if (
            transfer.direction == "rx"
            and get_dronecan_data_type(transfer.payload) != _types().Status
        ):
            self.health.count("other_transfer")

    def _on_status(self, event: Any) -> None:
        message = event.message
        esc_index = int(message.esc_index)
        wheel = self._wheel_of.get(esc_index)
        if wheel is None:
            self.health.error(
                "unknown_esc_index",
                f"{self.name}: esc.Status for ESC {esc_index} from node "
                f"{event.transfer.source_node_id}, not one of {self.esc.wheel_ids}",
            )
            return
        self._store(
            wheel,
            EscTelemetry(
                wheel=wheel,
                rpm=float(message.rpm) * self.esc.wheel_direction[wheel],
                voltage=float(message.voltage),
                current=float(message.current),
                temperature_c=float(message.temperature) - KELVIN_OFFSET,
                error_count=int(message.error_count),
                stamp=self.clock.now(),
            ),
        )
