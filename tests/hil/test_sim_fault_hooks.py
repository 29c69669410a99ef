"""The fault hooks the fault matrix added to the simulated devices, each seen by its real
driver: one ESC silent, an ESC restarting, the FC heading frozen or jumping, the LiDAR
losing rays, the camera black or slowed, and a CAN fault plan cleared. Bounded polls."""

from __future__ import annotations

import math

import numpy as np
import pytest
from support import wait_until
from support.esc_bench import EscBench
from support.links import fc_driver_args

from drivers.clock import SystemClock
from drivers.esc.can_link import bus_opener
from drivers.fc.mavlink_fc import MavlinkFlightController
from drivers.lidar.lds2d_lidar import Lds2dLidar
from hal.settings import Fc, LidarSettings
from rover_fw.config.schema import RoverConfig
from sim_hal.esc.faults import FaultPlan
from sim_hal.fc import SimFlightController, constant_turn
from sim_hal.lidar import PtyLidar

CLOCK = SystemClock()
THROTTLE = (0.1, 0.1, 0.1, 0.1)


def test_one_esc_goes_silent_and_comes_back() -> None:
    config = RoverConfig()
    with EscBench("dronecan", bus_opener("virtual", "hook-silent"), config) as bench:
        bench.drive(THROTTLE)
        wait_until(lambda: all(bench.driver.telemetry()), what="telemetry from all four")
        bench.node.set_telemetry(False, config.esc.wheel_ids[1])
        wait_until(
            lambda: [t is None for t in bench.driver.telemetry()] == [False, True, False, False],
            what="only the front-right wheel's telemetry lost",
        )
        assert bench.node.target_rpm(config.esc.wheel_ids[1]) != 0  # it still obeys
        bench.node.set_telemetry(True, config.esc.wheel_ids[1])
        wait_until(lambda: all(bench.driver.telemetry()), what="its telemetry back")
        with pytest.raises(KeyError, match="serves ESC ids"):
            bench.node.set_telemetry(False, 9)


def test_a_restarting_esc_goes_quiet_stops_and_boots_with_its_errors_cleared() -> None:
    config = RoverConfig()
    esc_id = config.esc.wheel_ids[2]
    with EscBench("dronecan", bus_opener("virtual", "hook-restart"), config) as bench:
        bench.drive(THROTTLE)
        bench.node.report_errors(esc_id, 2)
        wait_until(
            lambda: (t := bench.driver.telemetry()[2]) is not None and t.error_count == 2,
            what="two errors reported",
        )
        bench.node.restart(esc_id, downtime_s=0.6)
        assert bench.node.target_rpm(esc_id) == 0.0  # commands meanwhile are not heard
        wait_until(lambda: bench.driver.telemetry()[2] is None, what="the ESC quiet")
        assert bench.node.target_rpm(esc_id) == 0.0
        wait_until(
            lambda: (t := bench.driver.telemetry()[2]) is not None and t.error_count == 0,
            what="the ESC back with a zero error count",
        )
        wait_until(lambda: bench.node.target_rpm(esc_id) != 0.0, what="commands obeyed again")
        assert bench.node.health.snapshot()["restart"] == 1
        with pytest.raises(ValueError, match="downtime"):
            bench.node.restart(esc_id, 0.0)


def test_a_cleared_fault_plan_injects_nothing_more() -> None:
    plan = FaultPlan().arm(sends=3, opens=2, bus_off=1)
    assert plan.take("send")
    plan.clear()
    assert not any(plan.take(kind) for kind in ("send", "recv", "open", "bus_off"))
    assert plan.injected["send"] == 1


def test_the_fc_heading_freezes_and_jumps() -> None:
    settings = Fc(link_timeout_s=0.5, heartbeat_rate_hz=5.0, attitude_rate_hz=50)
    sim = SimFlightController(
        constant_turn(CLOCK, yaw0=0.0, yaw_rate=0.5), link="udpin", heartbeat_hz=5.0, clock=CLOCK
    )
    fc = MavlinkFlightController(fc_driver_args("udpin", sim), settings, CLOCK)
    try:
        wait_until(lambda: fc.attitude() is not None, what="an attitude")
        sim.freeze_heading()
        first = wait_until(fc.attitude, what="an attitude after the freeze")
        later = wait_until(
            lambda: (a := fc.attitude()) is not None and a.stamp > first.stamp + 0.3 and a,
            what="an attitude 0.3 s later",
        )
        assert later.yaw == pytest.approx(first.yaw, abs=0.02)  # frozen, freshly stamped
        sim.freeze_heading(False)
        live = wait_until(
            lambda: (a := fc.attitude()) is not None and abs(a.yaw - later.yaw) > 0.05 and a,
            what="the heading moving again",
        )
        sim.offset_heading(math.pi / 2)
        jumped = wait_until(
            lambda: (
                (a := fc.attitude()) is not None
                and abs(math.remainder(a.yaw - live.yaw, 2 * math.pi)) > 1.0
                and a
            ),
            what="the heading a quarter turn away",
        )
        expected = live.yaw + 0.5 * (jumped.stamp - live.stamp) + math.pi / 2
        assert math.remainder(jumped.yaw - expected, 2 * math.pi) == pytest.approx(0.0, abs=0.05)
    finally:
        fc.close()
        sim.close()


def test_the_published_heading_stays_within_plus_minus_pi() -> None:
    """A heading pushed past pi (here by a jump; drift does it too) wraps, as an
    autopilot's does; the driver refuses an ATTITUDE outside [-pi, pi]."""
    settings = Fc(link_timeout_s=0.5, heartbeat_rate_hz=5.0, attitude_rate_hz=50)
    sim = SimFlightController(constant_turn(CLOCK, yaw0=3.0), link="udpin", clock=CLOCK)
    fc = MavlinkFlightController(fc_driver_args("udpin", sim), settings, CLOCK)
    try:
        sim.offset_heading(0.5)
        wait_until(lambda: fc.health.snapshot().get("attitude", 0) >= 10, what="ten attitudes")
        attitude = fc.attitude()
        assert attitude is not None
        assert attitude.yaw == pytest.approx(3.5 - 2 * math.pi, abs=1e-3)
        assert "invalid_message" not in fc.health.snapshot()
    finally:
        fc.close()
        sim.close()


def test_lidar_rays_can_be_lost_and_restored() -> None:
    def wall(angles: np.ndarray) -> np.ndarray:
        return np.full(angles.shape, 2.0)

    settings = LidarSettings(min_range_m=0.05, max_range_m=12.0, restart_after_s=0.4)
    with PtyLidar("LD06", wall) as emu, Lds2dLidar("LD06", emu.port, settings=settings) as lidar:
        lost = np.arange(emu.samples) % 2 == 1
        emu.mask_rays(lost)

        def half_valid() -> bool:
            scan = lidar.scan()
            return scan is not None and np.isfinite(scan.ranges).sum() == emu.samples // 2

        wait_until(half_valid, what="a scan with every other ray missing")
        emu.mask_rays(None)
        wait_until(
            lambda: (s := lidar.scan()) is not None and np.isfinite(s.ranges).all(),
            what="every ray back",
        )
        with pytest.raises(ValueError, match="ray mask"):
            emu.mask_rays(np.ones(3, dtype=bool))


def test_the_camera_goes_black_and_slows_down() -> None:
    pytest.importorskip("pybullet")
    from sim_hal.camera import SimCamera
    from sim_hal.clock import SimClock
    from sim_hal.settings import SimSettings
    from sim_hal.world import World
    from sim_hal.world.loop import SimLoop

    at_once = SimSettings(sim={"camera_latency_s": 0.0})  # each frame counted when taken
    with World.open_floor((6.0, 6.0), at_once, backend="tiny") as world:
        world.set_robot_pose(-2.0, 0.0, 0.0)
        clock = SimClock(start=world.time)
        loop = SimLoop(world, clock, time_step_s=0.01)
        camera = SimCamera(world, clock, width=32, height=24, rate_hz=10.0)
        loop.add_hook(camera.tick)
        camera.freeze("black")
        loop.run_for(0.2)
        frame = camera.read(timeout=0.0)
        assert frame is not None and not frame.image.any()
        view = camera.view(frame.seq)
        assert view is not None and (view.image.seg == -1).all()  # nothing seen at all
        camera.freeze(None)
        camera.set_rate(1.0)
        before = camera.health.snapshot()["frames"]
        loop.run_for(2.0)
        assert camera.health.snapshot()["frames"] - before == 2  # one a simulated second
        live = camera.read(timeout=0.0)
        assert live is not None and live.image.any()
        with pytest.raises(ValueError, match="rate"):
            camera.set_rate(0.0)
