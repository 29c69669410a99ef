"""Simulated wheel ESCs on the CAN bus: a DroneCAN node and a set of VESCs.

``SimDroneCanEscNode`` and ``SimVescNode`` answer the real drivers over a python-can
bus, move their motors with first-order dynamics and seeded noise, publish the
protocol's statuses, stop the wheels when commands stop, and expose the actual
motor rpm (``motor_rpm``, ``rover_motor_rpm``) for the simulated world.
"""

from sim_hal.esc.dronecan_node import SimDroneCanEscNode
from sim_hal.esc.motor import MotorParams
from sim_hal.esc.node import SimEscNode, SimEscParams, rover_motor_rpm
from sim_hal.esc.vesc_node import SimVescNode

__all__ = [
    "MotorParams",
    "SimDroneCanEscNode",
    "SimEscNode",
    "SimEscParams",
    "SimVescNode",
    "rover_motor_rpm",
]
