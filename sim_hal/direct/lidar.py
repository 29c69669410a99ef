"""A LiDAR revolution from the world's ray caster behind :class:`hal.interfaces.Lidar`.

Like the LD06 on its pty (:class:`sim_hal.lidar.emitter.PtyLidar`): the ranges of a
revolution are taken at its start, in whole millimetres, and the scan is delivered when
the revolution ends, so the supervisor sees it one period old, as it does through the
real driver; angles and range limits are converted as the driver converts them
(``lidar.mount_yaw_deg - device angle``, no return or out of range -> nan).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from hal.devicestring import DeviceSpec
from hal.interfaces import Lidar
from hal.settings import LidarSettings
from hal.types import LaserScan
from sim_hal.direct.lookup import rig_device
from sim_hal.lidar.emitter import RangeSource, revolution_mm

LD06_SCAN_HZ = 10.0
LD06_SAMPLES = 456


class DirectLidar(Lidar):
    """:meth:`tick` finishes a revolution when one is due; :meth:`scan` is the newest."""

    def __init__(
        self,
        source: RangeSource,
        settings: LidarSettings,
        *,
        scan_hz: float = LD06_SCAN_HZ,
        samples: int = LD06_SAMPLES,
        now: float = 0.0,
    ) -> None:
        super().__init__()
        self.source = source
        self.settings = settings
        self.period = 1.0 / scan_hz
        self._cw_deg = np.arange(samples) * (360.0 / samples)
        ccw = np.deg2rad(settings.mount_yaw_deg - self._cw_deg)
        ccw = math.pi - np.remainder(math.pi - ccw, 2 * math.pi)  # into (-pi, pi]
        self._order = np.argsort(ccw, kind="stable")
        self._angles = ccw[self._order]
        self._next = now
        self._pending: np.ndarray | None = None
        self._scan: LaserScan | None = None
        self.held = False  # fault hook: the sensor stalls (no revolutions)

    @classmethod
    def from_spec(cls, spec: DeviceSpec, **context: Any) -> Lidar:
        """``sim``: the lockstep rig's LiDAR (``rig`` in the registry context)."""
        return rig_device(spec, context, "lidar")

    def tick(self, t: float) -> None:
        """Loop hook: at each revolution boundary deliver the last one and start the next."""
        if t + 1e-9 < self._next:
            return
        self._next = max(self._next + self.period, t)
        if self.held:
            self._pending = None
            return
        if self._pending is not None:
            self._scan = self._to_scan(self._pending, t)
            self.health.count("scans")
        self._pending = np.round(revolution_mm(self.source, self._cw_deg))

    def _to_scan(self, mm: np.ndarray, stamp: float) -> LaserScan:
        ranges = mm[self._order] / 1000.0
        valid = (ranges > 0) & (ranges >= self.settings.min_range_m)
        valid &= ranges <= self.settings.max_range_m
        return LaserScan(
            angles=self._angles.copy(), ranges=np.where(valid, ranges, np.nan), stamp=stamp
        )

    def scan(self) -> LaserScan | None:
        return self._scan

    def close(self) -> None:
        """Nothing to release: no port, no thread."""
