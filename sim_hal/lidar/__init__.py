"""Simulated 2D LiDARs: packet encoders (LD06, RPLIDAR A1) and a pty device."""

from sim_hal.lidar.emitter import PtyLidar, RangeSource
from sim_hal.lidar.ld06 import encode_ld06_packet
from sim_hal.lidar.rplidar import encode_rplidar_node, rplidar_scan_descriptor

__all__ = [
    "PtyLidar",
    "RangeSource",
    "encode_ld06_packet",
    "encode_rplidar_node",
    "rplidar_scan_descriptor",
]
