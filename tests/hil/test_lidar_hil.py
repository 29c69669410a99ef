"""The lds2d LiDAR driver against the simulated scanner writing the real protocol into a pty.

LD06 (free-running, CRC-8 packets) and RPLIDAR A1 (SCAN-started 5-byte nodes; its
motor line is DTR, which a pty refuses with ENOTTY). Corrupt packets and garbage
are mixed in by the emulator. Bounded polling only.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np
import pytest
from support import wait_until

from drivers.lidar.lds2d_lidar import Lds2dLidar, LidarModelError
from hal.registry import build_device
from hal.settings import LidarSettings
from hal.types import LaserScan
from rover_fw.config.schema import RoverConfig
from sim_hal.lidar import PtyLidar

SETTINGS = LidarSettings(min_range_m=0.05, max_range_m=12.0, restart_after_s=0.4)


def room(angles: np.ndarray) -> np.ndarray:
    """A wall 1.5 m ahead, 1 m to the left, and nothing (no return) to the right.

    The wedges end between the sample angles of both models, so the decoded angles'
    quantisation cannot move a sample across an edge.
    """
    ranges = np.full(angles.shape, np.nan)
    ahead = np.abs(angles) < math.radians(30.3)
    left = np.abs(angles - math.pi / 2) < math.radians(30.3)
    ranges[ahead] = 1.5 / np.cos(angles[ahead])
    ranges[left] = 1.0 / np.cos(angles[left] - math.pi / 2)
    return ranges


def _scans(lidar: Lds2dLidar, n: int) -> list[LaserScan]:
    seen: list[LaserScan] = []

    def collect() -> bool:
        scan = lidar.scan()
        if scan is not None and (not seen or scan is not seen[-1]):
            seen.append(scan)
        return len(seen) >= n

    wait_until(
        collect,
        what=f"{n} scans",
        detail=lambda: f"only {len(seen)} scans; health {lidar.health.snapshot()}",
    )
    return seen


MODELS = ("LD06", "RPLIDAR_A1")


@pytest.fixture(params=MODELS)
def pair(request: pytest.FixtureRequest) -> Iterator[tuple[PtyLidar, Lds2dLidar]]:
    emu = PtyLidar(request.param, room)
    lidar = Lds2dLidar(request.param, emu.port, settings=SETTINGS)
    yield emu, lidar
    lidar.close()
    emu.close()


def test_revolutions_match_the_scene(pair) -> None:
    emu, lidar = pair
    scan = _scans(lidar, 2)[-1]
    assert len(scan.angles) == emu.samples
    assert np.all(np.diff(scan.angles) > 0) and -math.pi < scan.angles[0]
    truth = room(scan.angles)
    hit = np.isfinite(truth)
    assert np.array_equal(np.isfinite(scan.ranges), hit)  # no return stays nan
    assert np.max(np.abs(scan.ranges[hit] - truth[hit])) < 0.002  # mm quantisation
    ahead = scan.ranges[np.argmin(np.abs(scan.angles))]
    assert ahead == pytest.approx(1.5, abs=0.01)


@pytest.mark.parametrize("model", MODELS)
def test_corrupt_packets_and_garbage_are_counted_and_decoding_stays_exact(model: str) -> None:
    # held until the driver has the port open: pyserial flushes the input on open, and
    # the totals below must cover the same bytes on both ends
    with (
        PtyLidar(model, room, held=True) as emu,
        Lds2dLidar(model, emu.port, settings=SETTINGS) as lidar,
    ):
        emu.garble(corrupt_every=23, garbage_every=17)
        emu.hold(False)
        _check_garbled_stream(emu, lidar)


def _check_garbled_stream(emu: PtyLidar, lidar: Lds2dLidar) -> None:
    scans = _scans(lidar, 4)
    wait_until(
        lambda: lidar.health.snapshot().get("corrupt_packets", 0) > 0,
        what="corrupt packets counted",
    )
    snap = lidar.health.snapshot()
    assert snap["garbage_bytes"] > 0
    assert emu.corrupted > 0
    for scan in scans[1:]:  # every decoded return is true; corrupted ones are missing
        truth = room(scan.angles)
        hit = np.isfinite(truth) & np.isfinite(scan.ranges)
        assert np.max(np.abs(scan.ranges[hit] - truth[hit])) < 0.002
        assert len(scan.angles) >= 0.85 * emu.samples
    emu.hold()  # stop the stream, then compare totals
    if emu.model == "LD06":  # CRC-protected: one count per corrupted packet, none lost
        wait_until(
            lambda: lidar.health.snapshot()["packets"] == emu.packets,
            what="every emulated packet received",
        )
        corrupt = lidar.health.snapshot()["corrupt_packets"]
        assert emu.corrupted <= corrupt <= emu.corrupted + 2  # + a rare false header
    assert emu.dropped_bytes == 0


def test_a_stalled_sensor_is_restarted(pair) -> None:
    emu, lidar = pair
    _scans(lidar, 1)
    emu.hold()
    wait_until(lambda: lidar.health.snapshot().get("restarts", 0) >= 1, what="a restart counted")
    assert "no valid data" in str(lidar.health.last_error)
    emu.hold(False)
    before = lidar.scan()
    wait_until(lambda: lidar.scan() is not before, what="a new scan after the restart")
    if emu.model == "RPLIDAR_A1":  # restarted with STOP + SCAN again
        assert emu.commands.count(0x20) >= 2


def test_rplidar_runs_on_a_port_where_dtr_fails() -> None:
    with PtyLidar("RPLIDAR_A1", room) as emu:
        lidar = Lds2dLidar("RPLIDAR_A1", emu.port, settings=SETTINGS)
        try:
            _scans(lidar, 1)
            assert lidar.health.snapshot()["dtr_unsupported"] == 1  # motor-on attempt
            assert emu.commands[:2] == [0x25, 0x20]  # STOP, then SCAN
        finally:
            lidar.close()
        assert lidar.health.snapshot()["dtr_unsupported"] == 2  # and motor-off on close
        wait_until(lambda: emu.commands[-1] == 0x25, what="STOP (0x25) sent on close")
        assert not emu.scanning


def test_mount_yaw_rotates_the_scan_into_the_rover_frame() -> None:
    with PtyLidar("LD06", room) as emu:
        turned = LidarSettings(mount_yaw_deg=90.0, restart_after_s=0.4)
        lidar = Lds2dLidar("LD06", emu.port, settings=turned)
        try:
            scan = _scans(lidar, 2)[-1]
        finally:
            lidar.close()
    # the sensor's "ahead" wall (1.5 m) is on the rover's left
    left = scan.ranges[np.argmin(np.abs(scan.angles - math.pi / 2))]
    assert left == pytest.approx(1.5, abs=0.01)


def test_registry_builds_the_driver_and_unknown_models_are_clear_errors() -> None:
    with PtyLidar("LD06", room) as emu:
        lidar = build_device("lidar", f"lds2d:LD06:{emu.port}", config=RoverConfig())
        try:
            assert isinstance(lidar, Lds2dLidar) and lidar.baud == 230400
            _scans(lidar, 1)
        finally:
            lidar.close()
    with pytest.raises(LidarModelError, match="unknown to lds2d; known:"):
        Lds2dLidar("LD99", "/dev/null")
    with pytest.raises(LidarModelError, match="has no framer here"):
        Lds2dLidar("NEATO-XV11", "/dev/null")
