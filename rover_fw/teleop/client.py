"""The ground-station end of the link: what teleop sends, and what it learns from the rover."""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from hal.interfaces import DeviceHealth
from hal.types import WHEEL_NAMES
from rover_fw.config.gcs_endpoint import parse_endpoint
from rover_fw.runtime.gcs.manual import AXIS_UNUSED
from rover_fw.runtime.gcs.messages import OBSTACLE_NAME, RPM_NAMES
from rover_fw.runtime.gcs.modes import CUSTOM_MODE_OF_REQUEST, GcsMode, state_name
from rover_fw.runtime.gcs.transport import MavlinkTransport
from statemachine.table import HALTED, MANUAL

TELEOP_SYSTEM_ID = 255  # ground stations conventionally use 255
TELEOP_COMPONENT_ID = mavlink.MAV_COMP_ID_MISSIONPLANNER
RESULTS = {
    value: entry.name.removeprefix("MAV_RESULT_")
    for value, entry in mavlink.enums["MAV_RESULT"].items()
}


@dataclass
class VehicleView:
    """The newest of everything the rover reported; ``None`` until it first arrives."""

    system_id: int | None = None
    component_id: int = 1
    state: str | None = None
    armed: bool = False
    heartbeat_at: float | None = None
    heading_deg: int | None = None
    speed_m_s: float | None = None
    voltage: float | None = None
    rpm: dict[str, float] = field(default_factory=dict)  # wheel name -> signed motor rpm
    obstacle_m: float | None = None
    texts: deque[str] = field(default_factory=lambda: deque(maxlen=5))
    last_ack: str | None = None


class TeleopClient:
    """Talks to one rover: HEARTBEAT as a GCS, mode requests, MANUAL_CONTROL, e-stop."""

    def __init__(
        self,
        url: str,
        *,
        key: bytes | None = None,
        link_id: int = 0,
        target_system: int | None = None,
    ) -> None:
        self.health = DeviceHealth()
        self.transport = MavlinkTransport(
            parse_endpoint(url),
            TELEOP_SYSTEM_ID,
            TELEOP_COMPONENT_ID,
            self.health,
            key=key,
            link_id=link_id,
        )
        self.view = VehicleView(system_id=target_system)
        self._fixed_target = target_system is not None
        self._rpm_wheel = dict(zip(RPM_NAMES, WHEEL_NAMES, strict=True))
        self.mode_answer: tuple[GcsMode, int] | None = None  # last set-mode request and result
        self._pending_mode: GcsMode | None = None

    def fileno(self) -> int:
        return self.transport.fileno()

    def close(self) -> None:
        self.transport.close()

    @property
    def connected(self) -> bool:
        return self.view.system_id is not None and self.view.heartbeat_at is not None

    def heartbeat_age(self, now: float | None = None) -> float | None:
        at = self.view.heartbeat_at
        return None if at is None else (time.monotonic() if now is None else now) - at

    # --- sending ----------------------------------------------------------------------------

    def send_heartbeat(self) -> None:
        self.transport.send(
            mavlink.MAVLink_heartbeat_message(
                mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3
            )
        )

    def send_manual(self, x: int, y: int, r: int) -> bool:
        """One MANUAL_CONTROL (z unused); False while no rover is known."""
        if self.view.system_id is None:
            return False
        return self.transport.send(
            mavlink.MAVLink_manual_control_message(self.view.system_id, x, y, AXIS_UNUSED, r, 0)
        )

    def request_mode(self, mode: GcsMode) -> bool:
        if self.view.system_id is None:
            return False
        self._pending_mode = mode
        return self._command(
            mavlink.MAV_CMD_DO_SET_MODE,
            mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            CUSTOM_MODE_OF_REQUEST[mode],
        )

    def estop(self) -> bool:
        """Disarm = e-stop on the rover (it holds and zeroes the wheels)."""
        if self.view.system_id is None:
            return False
        self.send_manual(0, 0, 0)
        return self._command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0)

    def _command(self, command: int, param1: float, param2: float) -> bool:
        assert self.view.system_id is not None
        return self.transport.send(
            mavlink.MAVLink_command_long_message(
                self.view.system_id,
                self.view.component_id,
                command,
                0,
                param1,
                param2,
                0,
                0,
                0,
                0,
                0,
            )
        )

    # --- receiving --------------------------------------------------------------------------

    def receive(self, timeout: float) -> int:
        """Read what arrived within ``timeout`` s into :attr:`view`; returns messages used."""
        used = 0
        for msg in self.transport.receive(timeout):
            used += self._apply(msg)
        return used

    def _apply(self, msg: mavlink.MAVLink_message) -> int:
        kind = msg.get_type()
        view = self.view
        if kind == "HEARTBEAT":
            if msg.type != mavlink.MAV_TYPE_GROUND_ROVER:
                return 0
            if view.system_id is None and not self._fixed_target:
                view.system_id, view.component_id = msg.get_srcSystem(), msg.get_srcComponent()
            if msg.get_srcSystem() != view.system_id:
                return 0
            view.component_id = msg.get_srcComponent()
            view.state = state_name(msg.custom_mode)
            view.armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            view.heartbeat_at = time.monotonic()
            return 1
        if view.system_id is None or msg.get_srcSystem() != view.system_id:
            return 0
        if kind == "VFR_HUD":
            view.heading_deg, view.speed_m_s = msg.heading, msg.groundspeed
        elif kind == "SYS_STATUS":
            view.voltage = None if msg.voltage_battery == 65535 else msg.voltage_battery / 1000
        elif kind == "NAMED_VALUE_FLOAT":
            if msg.name in self._rpm_wheel:
                view.rpm[self._rpm_wheel[msg.name]] = msg.value
            elif msg.name == OBSTACLE_NAME:
                view.obstacle_m = msg.value
        elif kind == "STATUSTEXT":
            view.texts.append(msg.text)
        elif kind == "COMMAND_ACK":
            self._on_ack(msg)
        else:
            return 0
        return 1

    def _on_ack(self, msg: mavlink.MAVLink_message) -> None:
        result = RESULTS.get(msg.result, str(msg.result))
        name = mavlink.enums["MAV_CMD"].get(msg.command)
        label = name.name.removeprefix("MAV_CMD_") if name is not None else str(msg.command)
        self.view.last_ack = f"{label}: {result}"
        if msg.command == mavlink.MAV_CMD_DO_SET_MODE and self._pending_mode is not None:
            self.mode_answer = (self._pending_mode, msg.result)
            if msg.result == mavlink.MAV_RESULT_ACCEPTED:
                # the next HEARTBEAT confirms; until then believe the ack
                self.view.state = {
                    GcsMode.MANUAL: MANUAL,
                    GcsMode.HOLD: HALTED,
                    GcsMode.AUTO: self.view.state,
                }[self._pending_mode]
            self._pending_mode = None
