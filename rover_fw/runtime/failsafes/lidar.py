"""The LiDAR kill-switch (paper appendix "Usage of 2D LiDAR"): halt when the commanded
motion would hit something. The LiDAR is never a navigation input.

Two checks so their reasons and resume rules stay apart:

- :class:`LidarHealth`: the kill-switch is blind (no scan, stale scan, malformed
  scan, too few valid returns) -> hold, whatever the command.
- :class:`LidarProximity`: a return lies in the corridor the commanded translation
  sweeps, or inside the footprint while the command rotates -> halt.

Corridor: the rover is a disc of radius ``R = robot_radius + margin``. A translation
along unit vector ``u`` sweeps the band ``|lateral| <= R`` ahead of the centre; a
return in it halts when its distance along ``u`` is at most ``R + reach``, where
``reach = halt_distance + v*(tick + scan_age) + v^2 / (2*brake_decel)``: the clearance
asked for, plus the travel before this halt acts (one tick, as measured:
``Observation.tick_s``, and the age of the scan's ranges: since its stamp, plus the
revolution it took, since a scan is stamped when it ends) and the braking distance.
Returns behind the centre do not block moving away, so the rover can always back out.
Rotation in place sweeps only the disc itself, so it halts only for a return inside the
*physical* disc (``robot_radius`` less a small range tolerance, ``spin_radius``): the
corridor margin guards motion toward an obstacle, and a turn moves toward none, so a
rover beside a wall can still turn away from it.

A command that translates and turns also sweeps the arc it drives: the band of
half-width ``R`` about the circle the centre follows while the body velocity and yaw rate
hold, up to ``R + reach`` along it. The straight band alone is blind to what lies inside
a turn (a door jamb, a wall's end): such a return entered it only when the body was a
few centimetres from it, too late to stop (docs/safety.md, "Contacts").
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass

import numpy as np

from hal.interfaces import DeviceHealth
from hal.types import LaserScan
from rover_fw.runtime.failsafes.base import (
    BodyMotion,
    Failsafe,
    Finding,
    Observation,
    ResumeRule,
    ScanView,
    all_finite,
)

#: Below these the command counts as not translating / not rotating.
MOVING_SPEED_M_S = 1e-3
MOVING_YAW_RAD_S = 1e-3


@dataclass(frozen=True)
class CorridorGeometry:
    radius: float  # robot_radius_m + corridor_margin_m
    halt_distance: float
    brake_decel: float
    spin_radius: float | None = None  # a turn halts for returns inside this; None: ``radius``

    @property
    def turn_radius(self) -> float:
        """Radius of the disc a rotation in place sweeps (the body, without the margin)."""
        return self.radius if self.spin_radius is None else self.spin_radius

    def reach(self, speed: float, latency: float) -> float:
        """Clearance ahead of the footprint edge that must be free at ``speed``."""
        return self.halt_distance + speed * max(latency, 0.0) + speed**2 / (2.0 * self.brake_decel)


@dataclass(frozen=True)
class CorridorHit:
    count: int
    nearest_ahead: float  # distance along the motion of the closest return in the corridor
    lateral: float  # its lateral offset


#: a revolution counts at most this long (RPLIDAR A1: 0.18 s); longer gaps are outages,
#: LidarHealth's finding
MAX_REVOLUTION_S = 0.25
#: returns this far behind the centre still count as level with it (1 mm)
ALONG_TOLERANCE_M = 1e-3


def corridor_hits(
    points: np.ndarray, motion: BodyMotion, geometry: CorridorGeometry, reach: float
) -> CorridorHit | None:
    """Returns in the space the commanded motion sweeps, or ``None`` when it is free."""
    if points.shape[0] == 0:
        return None
    r = geometry.radius
    inside = np.zeros(points.shape[0], dtype=bool)
    along = np.zeros(points.shape[0])
    lateral = np.zeros(points.shape[0])
    if motion.speed > MOVING_SPEED_M_S:
        ux, uy = motion.vx / motion.speed, motion.vy / motion.speed
        along = points[:, 0] * ux + points[:, 1] * uy
        lateral = points[:, 1] * ux - points[:, 0] * uy
        # a return level with the centre (along ~ 0, e.g. a wall beside the rover) counts
        # as ahead: rounding in the direction vector must not decide a halt either way
        inside |= (along >= -ALONG_TOLERANCE_M) & (along <= r + reach) & (np.abs(lateral) <= r)
        if abs(motion.yaw_rate) > MOVING_YAW_RAD_S:  # turning too: the arc it drives as well
            on_arc, arc_along, offset = _arc_band(points, motion, r, reach)
            only_arc = on_arc & ~inside  # reported by their distance along the arc
            along = np.where(only_arc, arc_along, along)
            lateral = np.where(only_arc, offset, lateral)
            inside |= on_arc
    if abs(motion.yaw_rate) > MOVING_YAW_RAD_S:
        dist = np.hypot(points[:, 0], points[:, 1])
        inside |= dist <= geometry.turn_radius
        if motion.speed <= MOVING_SPEED_M_S:
            along, lateral = dist, np.zeros_like(dist)
    if not inside.any():
        return None
    idx = np.flatnonzero(inside)
    k = idx[np.argmin(along[idx])]
    return CorridorHit(int(idx.size), float(along[k]), float(lateral[k]))


def _arc_band(
    points: np.ndarray, motion: BodyMotion, r: float, reach: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Returns within ``r`` of the circle the centre drives while the body velocity and yaw
    rate hold, up to ``r + reach`` along it; with their arc length and offset from it.

    The straight band alone misses what lies inside a turn: a door jamb the rover turns
    round entered it only a few centimetres before the body reached it.
    """
    w = motion.yaw_rate
    cx, cy = -motion.vy / w, motion.vx / w  # the turn's centre, body frame
    rho = math.hypot(cx, cy)
    rx, ry = points[:, 0] - cx, points[:, 1] - cy
    offset = np.hypot(rx, ry) - rho
    # angle from the rover to the return about the centre, in the sense of the turn; a
    # return level with the rover (1 mm behind) counts as ahead, as on the straight band
    tolerance = ALONG_TOLERANCE_M / rho
    turned = np.sign(w) * (np.arctan2(ry, rx) - math.atan2(-cy, -cx))
    turned = np.mod(turned + tolerance, 2.0 * math.pi) - tolerance
    length = rho * turned
    return (np.abs(offset) <= r) & (length <= r + reach), length, offset


class ScanViewer:
    """Turns a :class:`LaserScan` into a :class:`ScanView`, once per new scan, counting problems.

    Per the hal contract a ``nan`` range is "no return" (so is ``inf``); such beams
    are skipped, not errors. Malformed scans (non-finite angles, shapes that
    differ, not 1-D, empty) are counted as ``scan_malformed``; scans with fewer
    valid returns than ``min_valid_fraction`` as ``scan_blind``.
    """

    def __init__(
        self,
        health: DeviceHealth,
        mount_yaw_rad: float,
        min_range: float,
        max_range: float,
        min_valid_fraction: float,
    ) -> None:
        self._health = health
        self._mount = mount_yaw_rad
        self._min = min_range
        self._max = max_range
        self._min_fraction = min_valid_fraction
        self._last: tuple[LaserScan, ScanView] | None = None
        self._lock = threading.Lock()  # the control loop and an operator reset may both read

    def view(self, scan: LaserScan) -> ScanView:
        with self._lock:
            if self._last is not None and self._last[0] is scan:
                return self._last[1]
            result = self._build(scan)
            self._last = (scan, result)
            return result

    def _build(self, scan: LaserScan) -> ScanView:
        empty = np.zeros((0, 2))
        try:
            angles = np.asarray(scan.angles, dtype=float)
            ranges = np.asarray(scan.ranges, dtype=float)
            stamp = float(scan.stamp)
        except (TypeError, ValueError, AttributeError) as exc:
            return self._malformed(scan, f"scan is not numeric: {exc}", empty)
        if angles.ndim != 1 or ranges.shape != angles.shape:
            shapes = f"angles {angles.shape}, ranges {ranges.shape}"
            return self._malformed(scan, f"scan arrays must be 1-D and equal: {shapes}", empty)
        if angles.size == 0:
            return self._malformed(scan, "scan has no beams", empty)
        if not np.all(np.isfinite(angles)) or not math.isfinite(stamp):
            return self._malformed(scan, "scan has non-finite angles or stamp", empty)
        finite = np.isfinite(ranges)
        if not finite.all():
            self._health.count("scan_no_return_beams", int((~finite).sum()))
        if (ranges[finite] < 0).any():
            self._health.error("scan_negative_ranges", "scan has negative ranges")
        with np.errstate(invalid="ignore"):
            valid = finite & (ranges >= self._min) & (ranges <= self._max)
        theta = angles[valid] + self._mount
        points = np.column_stack([ranges[valid] * np.cos(theta), ranges[valid] * np.sin(theta)])
        fraction = float(valid.sum()) / float(angles.size)
        problem = None
        if fraction < self._min_fraction or not valid.any():
            problem = f"scan has {100 * fraction:.0f}% valid returns (blind)"
            self._health.error("scan_blind", problem)
        return ScanView(scan, points, fraction, problem)

    def _malformed(self, scan: LaserScan, problem: str, empty: np.ndarray) -> ScanView:
        self._health.error("scan_malformed", problem)
        return ScanView(scan, empty, 0.0, problem)


class LidarHealth(Failsafe):
    """Hold while the kill-switch cannot see: no scan, stale, malformed or blind."""

    name = "lidar_health"
    rule = ResumeRule.AUTO

    def __init__(self, timeout_s: float) -> None:
        self.timeout_s = timeout_s

    def check(self, obs: Observation) -> Finding | None:
        if "lidar" in obs.errors:
            return Finding(f"LiDAR read failed: {obs.errors['lidar']}")
        view = obs.scan
        if view is None:
            return Finding("no LiDAR scan yet: the kill-switch is blind")
        if view.problem is not None:
            return Finding(view.problem, {"valid_fraction": view.valid_fraction})
        age = obs.now - float(view.scan.stamp)
        if age > self.timeout_s or age < -self.timeout_s:
            return Finding(
                f"LiDAR scan is {age:.2f} s old (limit {self.timeout_s:.2f} s)", {"age_s": age}
            )
        return None


class LidarProximity(Failsafe):
    """Halt when a return lies where the commanded motion is about to go."""

    name = "lidar_proximity"
    rule = ResumeRule.AUTO

    def __init__(self, geometry: CorridorGeometry) -> None:
        self.geometry = geometry
        self._stamps: tuple[float | None, float] | None = None  # (previous, newest) scan stamp

    def revolution_s(self, stamp: float) -> float:
        """How long the newest revolution took: the time between the newest two scans.

        A scan is stamped when its revolution ends, so its ranges were measured up to this
        long before the stamp (the simulated LD06 takes all of them at the start).
        """
        if self._stamps is None or stamp != self._stamps[1]:
            self._stamps = (None if self._stamps is None else self._stamps[1], stamp)
        previous, newest = self._stamps
        return 0.0 if previous is None else min(max(newest - previous, 0.0), MAX_REVOLUTION_S)

    def check(self, obs: Observation) -> Finding | None:
        view = obs.scan
        if view is None:
            return None  # blindness is LidarHealth's finding
        revolution = self.revolution_s(float(view.scan.stamp))
        if obs.command is None:
            return None  # no command, no motion
        motion = obs.motion
        pose = obs.pose
        fresh = pose is not None and all_finite(pose.vx, pose.vy)
        measured = math.hypot(pose.vx, pose.vy) if fresh else 0.0  # type: ignore[union-attr]
        speed = max(motion.speed, measured)  # braking starts from the faster of the two
        latency = obs.tick_s + max(obs.now - float(view.scan.stamp), 0.0) + revolution
        reach = self.geometry.reach(speed, latency)
        hit = corridor_hits(view.points, motion, self.geometry, reach)
        if hit is None:
            return None
        translating = motion.speed > MOVING_SPEED_M_S
        clearance = hit.nearest_ahead - self.geometry.radius
        where = (
            f"{clearance:.2f} m ahead of the footprint in the commanded direction"
            if translating
            else f"inside the footprint ({hit.nearest_ahead:.2f} m from centre) while rotating"
        )
        return Finding(
            f"obstacle {where}",
            {
                "returns": hit.count,
                "along_m": hit.nearest_ahead,
                "lateral_m": hit.lateral,
                "reach_m": reach,
                "latency_s": latency,
                "speed_m_s": speed,
                "vx": motion.vx,
                "vy": motion.vy,
                "yaw_rate": motion.yaw_rate,
            },
        )
