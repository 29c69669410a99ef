"""The MAVLink FC driver against the simulated autopilot over real wires.

Wires: loopback UDP in both directions, loopback TCP, and a serial line on a pty.
Every wait is a bounded poll with a deadline; nothing asserts on elapsed time.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import pytest
from support import wait_until
from support.links import SimLink, fc_driver_args, free_udp_port

from drivers.clock import SystemClock
from drivers.fc.mavlink2 import dialect
from drivers.fc.mavlink_fc import MavlinkFlightController
from hal.registry import build_device
from hal.settings import Fc
from rover_fw.config.schema import RoverConfig
from sim_hal.fc import FcNoise, SimFlightController, constant_turn

CLOCK = SystemClock()
FAST = Fc(link_timeout_s=0.5, heartbeat_rate_hz=5.0, attitude_rate_hz=50, imu_rate_hz=50)


def _pair(
    wire: str, settings: Fc = FAST, noise: FcNoise | None = None, yaw_rate: float = 0.2
) -> tuple[SimFlightController, MavlinkFlightController]:
    """Sim autopilot and driver connected over ``wire``."""
    source = constant_turn(CLOCK, yaw0=0.5, yaw_rate=yaw_rate)
    if wire == "udp, driver listens":
        port = free_udp_port()
        fc = MavlinkFlightController(
            {"transport": "udpin", "host": "127.0.0.1", "port": port}, settings, CLOCK
        )
        sim = SimFlightController(
            source, link="udpout", port=port, noise=noise, heartbeat_hz=5.0, clock=CLOCK
        )
        return sim, fc
    link: SimLink = {"udp, driver sends": "udpin", "tcp": "tcpin", "serial pty": "pty"}[wire]
    sim = SimFlightController(source, link=link, noise=noise, heartbeat_hz=5.0, clock=CLOCK)
    return sim, MavlinkFlightController(fc_driver_args(link, sim), settings, CLOCK)


WIRES = ("udp, driver sends", "udp, driver listens", "tcp", "serial pty")


@pytest.fixture(params=WIRES)
def link(
    request: pytest.FixtureRequest,
) -> Iterator[tuple[SimFlightController, MavlinkFlightController]]:
    sim, fc = _pair(request.param)
    yield sim, fc
    fc.close()
    sim.close()


def test_heartbeats_both_ways_and_rates_acknowledged(link) -> None:
    sim, fc = link
    wait_until(fc.link_ok, what="the FC link up")
    wait_until(lambda: sim.companion_heartbeats >= 2, what="two companion heartbeats at the sim")
    wait_until(
        lambda: set(fc.interval_status().values()) == {"accepted"},
        what="every message rate accepted",
    )
    assert sim.intervals_us == {"ATTITUDE": 20_000, "RAW_IMU": 20_000}
    assert fc.health.snapshot()["command_ack"] >= 2


def test_heading_yaw_rate_and_imu_follow_the_source(link) -> None:
    _sim, fc = link
    wait_until(
        lambda: fc.attitude() is not None and fc.imu() is not None,
        what="an attitude and an IMU sample",
    )
    first = fc.attitude()
    assert first is not None
    wait_until(
        lambda: fc.attitude().stamp > first.stamp + 0.2,  # type: ignore[union-attr]
        what="an attitude 0.2 s newer than the first",
    )
    att, imu = fc.attitude(), fc.imu()
    assert att is not None and imu is not None
    assert att.yaw_rate == pytest.approx(0.2, abs=1e-6)
    assert imu.gyro[2] == pytest.approx(0.2, abs=1e-3)
    assert imu.accel[2] == pytest.approx(9.80665, abs=0.01)
    assert -math.pi < att.yaw <= math.pi
    assert math.remainder(att.yaw - first.yaw - 0.2 * (att.stamp - first.stamp), 2 * math.pi) == (
        pytest.approx(0.0, abs=0.05)
    )  # the heading advanced at the source's rate between two receptions


def test_link_loss_is_detected_reported_and_regained(link) -> None:
    sim, fc = link
    wait_until(fc.link_ok, what="the FC link up")
    sim.silence()
    wait_until(lambda: not fc.link_ok(), what="the link declared lost")
    wait_until(lambda: fc.health.snapshot().get("link_lost", 0) == 1, what="link_lost counted")
    assert "no HEARTBEAT" in str(fc.health.last_error)
    requests = fc.health.snapshot().get("interval_request", 0)  # none go out while lost
    sim.silence(False)
    wait_until(fc.link_ok, what="the FC link up")
    wait_until(
        lambda: fc.health.snapshot().get("link_regained", 0) == 1, what="link_regained counted"
    )
    # both rates are asked for again after a loss (an autopilot that rebooted forgot them)
    wait_until(
        lambda: fc.health.snapshot()["interval_request"] >= requests + 2,
        what="both rates requested again",
    )
    wait_until(
        lambda: set(fc.interval_status().values()) == {"accepted"},
        what="every message rate accepted",
    )


def test_garbage_and_bad_crc_are_counted_and_the_link_survives() -> None:
    sim, fc = _pair("serial pty")
    try:
        wait_until(lambda: fc.attitude() is not None, what="a first attitude")
        mav = dialect().MAVLink(None, srcSystem=1, srcComponent=1)
        bad = bytearray(mav.attitude_encode(1, 0, 0, 1.0, 0, 0, 0).pack(mav))
        bad[-3] ^= 0xFF
        for _ in range(5):
            sim.inject(b"\x00\x01garbage\x02" + bytes(bad))
        wait_until(
            lambda: fc.health.snapshot().get("bad_data", 0) >= 5, what="five bad frames counted"
        )
        seen = fc.attitude()
        assert seen is not None
        wait_until(
            lambda: fc.attitude().stamp > seen.stamp,  # type: ignore[union-attr]
            what="an attitude after the garbage",
        )
        assert fc.link_ok()
    finally:
        fc.close()
        sim.close()


def test_unanswered_rate_requests_give_up_and_are_reported() -> None:
    """A vehicle that never acks: bounded retries, then an error naming the message."""
    settings = Fc(link_timeout_s=0.5, heartbeat_rate_hz=5.0, command_retries=2)
    sim, fc = _pair("udp, driver sends", settings)
    try:
        sim.drop_commands()
        wait_until(
            lambda: fc.health.snapshot().get("interval_unacknowledged", 0) >= 1,
            what="an unacknowledged rate request reported",
        )
        assert "SET_MESSAGE_INTERVAL ATTITUDE" in str(fc.health.last_error)
        assert fc.interval_status()["ATTITUDE"] == "pending"
    finally:
        fc.close()
        sim.close()


def test_noise_and_drift_reach_the_driver_seeded() -> None:
    noise = FcNoise(yaw_std=0.05, gyro_std=0.02, gyro_bias=0.05, seed=3)
    sim, fc = _pair("udp, driver sends", noise=noise, yaw_rate=0.0)
    try:
        samples: list[float] = []

        def collect() -> bool:
            att = fc.attitude()
            if att is not None and (not samples or att.yaw_rate != samples[-1]):
                samples.append(att.yaw_rate)
            return len(samples) >= 40

        wait_until(collect, timeout=10.0, what="40 distinct yaw-rate samples")
        # a gyro bias of 0.05 rad/s under 0.02 rad/s of white noise
        assert sum(samples) / len(samples) == pytest.approx(0.05, abs=0.015)
        assert max(samples) - min(samples) > 0.02
    finally:
        fc.close()
        sim.close()


def test_registry_builds_the_driver_from_a_device_string() -> None:
    sim = SimFlightController(constant_turn(CLOCK), link="udpin", heartbeat_hz=5.0)
    config = RoverConfig(fc=FAST)
    fc = build_device("fc", f"mavlink:udpout:127.0.0.1:{sim.port}", config=config, clock=CLOCK)
    try:
        assert isinstance(fc, MavlinkFlightController)
        wait_until(fc.link_ok, what="the FC link up")
    finally:
        fc.close()
        sim.close()


def test_a_missing_serial_device_is_a_clear_error() -> None:
    with pytest.raises(Exception, match="/dev/ttyNOPE"):
        MavlinkFlightController({"transport": "serial", "device": "/dev/ttyNOPE", "baud": 57600})
