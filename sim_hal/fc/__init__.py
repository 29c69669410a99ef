"""Simulated flight controller: a MAVLink 2 vehicle on loopback UDP or a pty."""

from sim_hal.fc.endpoint import SimFlightController
from sim_hal.fc.noise import FcNoise
from sim_hal.fc.sources import HeadingSource, constant_turn

__all__ = ["FcNoise", "HeadingSource", "SimFlightController", "constant_turn"]
