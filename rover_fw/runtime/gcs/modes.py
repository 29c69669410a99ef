"""State-machine states as MAVLink modes, and the modes a ground station may request.

The HEARTBEAT says ``MAV_AUTOPILOT_ARDUPILOTMEGA`` with ``MAV_TYPE_GROUND_ROVER``
so MAVProxy, QGroundControl and Mission Planner decode ``custom_mode`` with
ArduRover's table: the states that mean what an ArduRover mode means take its
number (manual = MANUAL 0, halted = HOLD 4, navigate = AUTO 10), so those names
show and ``mode MANUAL|HOLD|AUTO`` works unchanged. The other states get
numbers of their own from 100 up, clear of ArduRover's, so every state stays
distinct on the wire (MAVProxy shows them as ``Mode(101)``; STATUSTEXT names
each transition). docs/gcs.md holds the table.
"""

from __future__ import annotations

import math
from enum import StrEnum

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from statemachine.table import (
    DONE,
    FAILED,
    HALTED,
    IDLE,
    LOOK_AROUND,
    MANUAL,
    MOVING,
    NAVIGATE,
    TARGET_LOCK,
    TRAPPED,
)


class GcsMode(StrEnum):
    """What a ground station can ask for; the runtime maps it onto the state machine."""

    MANUAL = "manual"  # drive by MANUAL_CONTROL
    AUTO = "auto"  # run (or resume) the autonomous mission
    HOLD = "hold"  # stop and stay stopped


#: state name -> HEARTBEAT custom_mode
CUSTOM_MODE: dict[str, int] = {
    MANUAL: 0,  # ArduRover MANUAL
    HALTED: 4,  # ArduRover HOLD
    NAVIGATE: 10,  # ArduRover AUTO
    IDLE: 100,
    LOOK_AROUND: 101,
    TARGET_LOCK: 102,
    TRAPPED: 103,
    DONE: 104,
    FAILED: 105,
}
#: custom_mode sent for a state this table does not know (a state added later)
UNKNOWN_CUSTOM_MODE = 199
STATE_OF_CUSTOM_MODE: dict[int, str] = {number: state for state, number in CUSTOM_MODE.items()}

#: states in which the mission drives itself (base_mode AUTO_ENABLED | GUIDED_ENABLED)
AUTONOMOUS_STATES = frozenset(MOVING)

#: custom_mode a SET_MODE / MAV_CMD_DO_SET_MODE may carry -> the mode it asks for
REQUESTABLE: dict[int, GcsMode] = {
    CUSTOM_MODE[MANUAL]: GcsMode.MANUAL,
    CUSTOM_MODE[HALTED]: GcsMode.HOLD,
    CUSTOM_MODE[NAVIGATE]: GcsMode.AUTO,
}
CUSTOM_MODE_OF_REQUEST: dict[GcsMode, int] = {mode: num for num, mode in REQUESTABLE.items()}


def custom_mode(state: str) -> int:
    """HEARTBEAT custom_mode of ``state``; :data:`UNKNOWN_CUSTOM_MODE` when not in the table."""
    return CUSTOM_MODE.get(state, UNKNOWN_CUSTOM_MODE)


def state_name(number: int) -> str:
    """The state a HEARTBEAT custom_mode stands for (``mode(N)`` when not ours)."""
    return STATE_OF_CUSTOM_MODE.get(number, f"mode({number})")


def base_mode(state: str, moving: bool) -> int:
    """MAV_MODE_FLAG bits: custom mode always, armed while moving, manual or auto by state."""
    flags = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    if moving:
        flags |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    if state == MANUAL:
        flags |= mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
    elif state in AUTONOMOUS_STATES:
        flags |= mavlink.MAV_MODE_FLAG_AUTO_ENABLED | mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
    return flags


def system_status(state: str, halted_by_supervisor: bool) -> int:
    """MAV_STATE: critical while a supervisor trip holds, active while driving, else standby."""
    if halted_by_supervisor:
        return mavlink.MAV_STATE_CRITICAL
    if state == MANUAL or state in AUTONOMOUS_STATES:
        return mavlink.MAV_STATE_ACTIVE
    return mavlink.MAV_STATE_STANDBY


def requested_mode(custom: float) -> GcsMode | None:
    """The mode a set-mode request asks for, or ``None`` when it is not one we accept."""
    if not math.isfinite(custom) or custom != int(custom):
        return None
    return REQUESTABLE.get(int(custom))
