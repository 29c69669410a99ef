"""A simulated DroneCAN ESC node: obeys ``esc.RawCommand``, publishes ``esc.Status``.

One node (``node_id``, default 20) serves every ESC index in ``params.esc_ids``,
like a four-in-one ESC board: ``cmd[i]`` (-8191..8191) sets ESC ``i`` to
``cmd[i] / 8191 x max_motor_rpm``. Each status carries rpm, voltage, current,
temperature in Kelvin, ``error_count`` (raised by :meth:`report_errors`) and
``power_rating_pct``. The node's NodeStatus turns to WARNING while any ESC
reports errors.
"""

from __future__ import annotations

import time
from typing import Any

import dronecan
from dronecan.node import Node

from drivers.esc.can_link import BusOpener
from drivers.esc.dronecan_link import LinkDriver
from hal.interfaces import Clock
from sim_hal.esc.motor import MotorState
from sim_hal.esc.node import SimEscNode, SimEscParams

RAW_COMMAND_MAX = 8191
KELVIN_OFFSET = 273.15
RPM_LIMIT = 2**17 - 1  # int18 rpm field


def _esc() -> Any:
    return dronecan.uavcan.equipment.esc


class SimDroneCanEscNode(SimEscNode):
    """DroneCAN ESC node on the far side of the bus; call :meth:`start` to run it."""

    def __init__(
        self,
        opener: BusOpener,
        params: SimEscParams | None = None,
        clock: Clock | None = None,
        *,
        node_id: int = 20,
        name: str = "sim-dronecan-esc",
    ) -> None:
        super().__init__(opener, params, clock, name=name)
        bad = [i for i in self.params.esc_ids if not 0 <= i < 32]
        if bad:
            self.link.close()
            raise ValueError(f"DroneCAN esc_index is 5 bits: ids {bad} are not in 0..31")
        self.node_id = node_id
        self._driver = LinkDriver(self.link, self.health)
        status = dronecan.uavcan.protocol.NodeStatus()
        self._health_ok = status.HEALTH_OK
        self._health_warning = status.HEALTH_WARNING
        self._node = Node(
            self._driver, node_id=node_id, node_status_interval=1.0, mode=status.MODE_OPERATIONAL
        )
        self._node.node_info.name = "rover_fw.sim.esc"
        self._node.add_handler(_esc().RawCommand, self._on_raw_command)

    def _on_raw_command(self, event: Any) -> None:
        cmd = list(event.message.cmd)
        scale = self.params.motor.max_motor_rpm / RAW_COMMAND_MAX
        for esc_id in self.params.esc_ids:
            if esc_id < len(cmd):
                self._command(esc_id, int(cmd[esc_id]) * scale)

    def _service(self, deadline: float) -> None:
        self._driver.wait(max(0.0, deadline - time.monotonic()))
        self._driver.begin_spin()
        try:
            self._node.spin(0)
        except Exception as exc:  # a malformed transfer from the bus
            self.health.error("bad_transfer", f"{self.name}: {exc}")

    def _publish(self, states: dict[int, MotorState], errors: dict[int, int]) -> None:
        status_type = _esc().Status
        max_rpm = self.params.motor.max_motor_rpm
        self._node.health = self._health_warning if any(errors.values()) else self._health_ok
        for esc_id, state in states.items():
            power = min(127, round(abs(state.target_rpm) / max_rpm * 100))
            message = status_type(
                error_count=errors[esc_id] & 0xFFFFFFFF,
                voltage=state.voltage,
                current=state.current_in,
                temperature=state.temperature_c + KELVIN_OFFSET,
                rpm=max(-RPM_LIMIT, min(RPM_LIMIT, round(state.rpm))),
                power_rating_pct=power,
                esc_index=esc_id,
            )
            self._node.broadcast(message)
