"""Samples -> one :class:`hal.types.LaserScan` per revolution, in the rover's frame.

Devices count angles clockwise from their own forward axis; the HAL wants CCW
from the rover's forward axis, so angle = mount_yaw - device_angle, wrapped to
(-pi, pi] and sorted. A distance of 0 (no return) or outside [min, max] range is
``nan``. The first revolution after start is partial and never published, and a
revolution with too few samples (resync debris) is dropped and counted, as is one
that never ends (angles stuck or garbled): its samples would otherwise pile up for ever.
"""

from __future__ import annotations

import math

import numpy as np

from drivers.lidar.framing import Sample
from hal.interfaces import DeviceHealth
from hal.settings import LidarSettings
from hal.types import LaserScan

#: Most samples one revolution may hold: several times any supported head's (LD06 ~450,
#: RPLIDAR A1 ~720, C1 ~500); more means the angle never wrapped.
MAX_POINTS_PER_SCAN = 4096


class RevolutionAssembler:
    """Groups samples into revolutions at the S flag (RPLIDAR) or the angle wrap (LD06)."""

    def __init__(self, settings: LidarSettings, health: DeviceHealth) -> None:
        self.settings = settings
        self.health = health
        self._samples: list[Sample] = []
        self._prev_angle: float | None = None
        self._seen_boundary = False

    def restart(self) -> None:
        """Forget the revolution in progress (the port was reopened)."""
        self._samples = []
        self._prev_angle = None
        self._seen_boundary = False

    def add(self, samples: list[Sample], stamp: float) -> list[LaserScan]:
        scans: list[LaserScan] = []
        for sample in samples:
            wrapped = self._prev_angle is not None and sample.angle_deg + 180.0 < self._prev_angle
            if (sample.starts_revolution or wrapped) and self._samples:
                scan = self._finish(stamp)
                if scan is not None:
                    scans.append(scan)
                self._samples = []
            self._prev_angle = sample.angle_deg
            self._samples.append(sample)
            if len(self._samples) > MAX_POINTS_PER_SCAN:
                self.health.error(
                    "long_scans",
                    f"no revolution boundary in {MAX_POINTS_PER_SCAN} samples: dropped",
                )
                self._samples = []
                self._seen_boundary = False  # the next boundary ends a partial revolution
        return scans

    def _finish(self, stamp: float) -> LaserScan | None:
        if not self._seen_boundary:
            self._seen_boundary = True
            return None  # began mid-revolution
        if len(self._samples) < self.settings.min_points_per_scan:
            self.health.error(
                "short_scans",
                f"revolution with {len(self._samples)} samples "
                f"(< lidar.min_points_per_scan={self.settings.min_points_per_scan}) dropped",
            )
            return None
        cw = np.fromiter((s.angle_deg for s in self._samples), float, len(self._samples))
        dist = np.fromiter((s.dist_mm for s in self._samples), float, len(self._samples))
        inten = np.fromiter((s.intensity for s in self._samples), float, len(self._samples))
        ccw = np.deg2rad(self.settings.mount_yaw_deg - cw)
        ccw = math.pi - np.remainder(math.pi - ccw, 2 * math.pi)  # into (-pi, pi]
        ranges = dist / 1000.0
        valid = (dist > 0) & (ranges >= self.settings.min_range_m)
        valid &= ranges <= self.settings.max_range_m
        ranges = np.where(valid, ranges, np.nan)
        order = np.argsort(ccw, kind="stable")
        self.health.count("scans")
        return LaserScan(
            angles=ccw[order], ranges=ranges[order], stamp=stamp, intensities=inten[order]
        )
