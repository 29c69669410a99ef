"""Odometry: wheel rpm and the FC heading fused in a Kalman filter -> pose and distance."""

from rover_fw.odometry.ekf import PlanarEkf
from rover_fw.odometry.odometry import Odometry

__all__ = ["Odometry", "PlanarEkf"]
