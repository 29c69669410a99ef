"""Simulated flight controller: a MAVLink 2 vehicle on loopback UDP or a pty."""

from sim_hal.fc.noise import FcNoise
from sim_hal.fc.sources import HeadingSource, constant_turn
from sim_hal.fc.vehicle import SimFlightController

__all__ = ["FcNoise", "HeadingSource", "SimFlightController", "constant_turn"]
