"""The safety supervisor against fake devices: what reaches the ESC bus, tick by tick."""

from __future__ import annotations

import math
import threading
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from support import FakeEsc, FakeFc, FakeLidar, ManualClock, wait_until

from drivers.clock import SystemClock
from hal.types import (
    LaserScan,
    MotionCommand,
    Pose,
    WheelCommand,
)
from rover_fw.config.schema import RoverConfig
from rover_fw.runtime.recorder import Recorder
from rover_fw.runtime.recording_reader import read_recording
from rover_fw.runtime.supervisor import Supervisor
from rover_fw.runtime.trips import EventKind, SupervisorEvent

CONFIG = RoverConfig()
CAP = CONFIG.limits.throttle_cap
RESUME = CONFIG.supervisor.resume_clear_s
PERIOD = 1.0 / CONFIG.pipeline.control_rate_hz


class Rig:
    def __init__(self, config: RoverConfig = CONFIG) -> None:
        self.clock = ManualClock(100.0)
        self.esc = FakeEsc(self.clock)
        self.fc = FakeFc(self.clock)
        self.lidar = FakeLidar(self.clock)
        self.distance = 0.0
        self.events: list[object] = []
        self.sup = Supervisor(
            config,
            self.esc,
            self.clock,
            lidar=self.lidar,
            fc=self.fc,
            odometry=lambda: Pose(distance=self.distance, stamp=self.clock.t),
            on_event=self.events.append,
        )

    def step(self, command: MotionCommand | WheelCommand | None = None) -> WheelCommand:
        """One control period: submit (as the decision stage would), tick, advance time."""
        if command is not None:
            self.sup.submit(command)
        out = self.sup.tick()
        assert self.esc.sent[-1] is out
        self.clock.t += PERIOD
        return out

    def run(self, seconds: float, command: MotionCommand | WheelCommand | None) -> WheelCommand:
        out = self.esc.sent[-1] if self.esc.sent else WheelCommand.stop()
        for _ in range(round(seconds / PERIOD)):
            out = self.step(command)
        return out


FORWARD = MotionCommand(vx=0.3)


def _moving(rig: Rig, command: MotionCommand | WheelCommand = FORWARD) -> None:
    out = rig.run(RESUME + 0.1, command)
    assert not rig.sup.halted, rig.sup.reasons
    assert not out.is_zero()


# -- the kill-switch -------------------------------------------------------------------
def test_halt_takes_effect_in_the_tick_that_sees_the_obstacle() -> None:
    rig = Rig()
    _moving(rig)
    rig.lidar.obstacles = [(0.5, 0.0)]
    out = rig.step(FORWARD)
    assert out.is_zero()
    assert rig.sup.halted and rig.sup.proximity_halted
    trip = rig.events[-1]
    assert trip.kind is EventKind.TRIP and trip.check == "lidar_proximity"  # type: ignore[attr-defined]
    assert "ahead of the footprint" in trip.reason  # type: ignore[attr-defined]


def test_proximity_halt_resumes_once_clear_for_resume_clear_s() -> None:
    rig = Rig()
    _moving(rig)
    rig.lidar.obstacles = [(0.5, 0.0)]
    rig.run(1.0, FORWARD)
    assert rig.sup.proximity_halt_s() == pytest.approx(1.0, abs=1e-6)
    rig.lidar.obstacles = []
    held = rig.run(RESUME - 2 * PERIOD, FORWARD)
    assert held.is_zero() and rig.sup.halted
    rig.run(3 * PERIOD, FORWARD)
    assert not rig.sup.halted and not rig.esc.sent[-1].is_zero()
    assert rig.sup.proximity_halt_s() == 0.0
    assert rig.events[-1].kind is EventKind.RESUME  # type: ignore[attr-defined]


def test_an_obstacle_ahead_lets_the_rover_back_away() -> None:
    rig = Rig()
    rig.lidar.obstacles = [(0.4, 0.0)]
    back = rig.run(RESUME + 0.1, MotionCommand(vx=-0.3))
    assert not rig.sup.halted and back.throttle[0] < 0


def test_rotation_in_place_halts_only_for_something_inside_the_footprint() -> None:
    rig = Rig()
    turn = MotionCommand(yaw_rate=1.0)
    rig.lidar.obstacles = [(0.4, 0.0)]
    _moving(rig, turn)
    rig.lidar.obstacles = [(0.15, 0.1)]
    assert rig.step(turn).is_zero()


def test_stale_missing_or_failing_lidar_holds() -> None:
    rig = Rig()
    _moving(rig)
    rig.lidar.stale = True
    assert rig.step(FORWARD).is_zero()
    assert any("old" in r for r in rig.sup.reasons)
    rig.lidar.stale = False
    _moving(rig)
    rig.lidar.fail = OSError("serial port vanished")
    assert rig.step(FORWARD).is_zero()
    assert rig.sup.health.snapshot()["lidar_read_error"] == 1
    assert any("serial port vanished" in r for r in rig.sup.reasons)


def test_no_lidar_is_refused_unless_explicitly_allowed() -> None:
    clock = ManualClock(100.0)
    with pytest.raises(ValueError, match="require_lidar"):
        Supervisor(CONFIG, FakeEsc(clock), clock, lidar=None, fc=None, odometry=None)
    relaxed = CONFIG.model_copy(
        update={"supervisor": CONFIG.supervisor.model_copy(update={"require_lidar": False})}
    )
    sup = Supervisor(relaxed, FakeEsc(clock), clock, lidar=None, fc=None, odometry=None)
    assert "lidar_proximity" not in sup.checks


# -- cap, watchdog, link, ESC, distance --------------------------------------------------
def test_throttle_cap_scales_uniformly_and_is_never_exceeded() -> None:
    rig = Rig()
    out = rig.run(RESUME + 0.1, MotionCommand(vx=5.0, vy=2.0, yaw_rate=1.0))
    assert max(abs(t) for t in out.throttle) == pytest.approx(CAP)
    raw = rig.sup.drive.kinematics.to_wheels(5.0, 2.0, 1.0)
    assert np.array(out.throttle) / CAP == pytest.approx(raw / np.max(np.abs(raw)))
    wheel = rig.run(RESUME + 0.1, WheelCommand((1.0, -0.5, 0.5, 0.25)))
    assert wheel.throttle == pytest.approx((CAP, -CAP / 2, CAP / 2, CAP / 4))
    assert rig.sup.health.snapshot()["capped"] > 0


def test_watchdog_holds_without_fresh_decisions_and_resumes_when_they_return() -> None:
    rig = Rig()
    _moving(rig)
    timeout = CONFIG.supervisor.command_timeout_s
    rig.run(timeout - PERIOD, None)  # the decision stage went quiet
    assert not rig.esc.sent[-1].is_zero()
    rig.run(3 * PERIOD, None)
    assert rig.esc.sent[-1].is_zero()
    assert any(r.startswith("command_watchdog: no fresh decision") for r in rig.sup.reasons)
    _moving(rig)


def test_fc_link_loss_holds_and_resumes_automatically() -> None:
    rig = Rig()
    _moving(rig)
    rig.fc.link = False
    assert rig.step(FORWARD).is_zero()
    assert "fc_link: FC link lost (no heartbeat)" in rig.sup.reasons
    rig.fc.link = True
    _moving(rig)


def test_esc_telemetry_loss_holds_and_resumes_automatically() -> None:
    rig = Rig()
    _moving(rig)
    rig.esc.lost = {1}
    assert rig.step(FORWARD).is_zero()
    assert any("front_right" in r for r in rig.sup.reasons)
    rig.esc.lost = set()
    _moving(rig)


def test_esc_error_latches_until_an_explicit_reset() -> None:
    rig = Rig()
    _moving(rig)
    rig.esc.errors[2] = 1
    assert rig.step(FORWARD).is_zero()
    rig.run(5.0, FORWARD)
    assert rig.sup.halted and rig.esc.sent[-1].is_zero()  # no automatic resume
    outcome = rig.sup.reset(["esc_errors"], by="test")
    assert outcome.cleared == ("esc_errors",)
    assert rig.events[-1].kind is EventKind.RESET  # type: ignore[attr-defined]
    assert not rig.step(FORWARD).is_zero()


def test_distance_limit_latches_fails_the_mission_and_refuses_reset() -> None:
    rig = Rig()
    _moving(rig)
    rig.distance = CONFIG.limits.distance_limit_m + 0.1
    assert rig.step(FORWARD).is_zero()
    assert rig.sup.mission_failed is not None and "mission failed" in rig.sup.mission_failed
    outcome = rig.sup.reset(by="test")
    assert "distance_limit" in outcome.refused
    assert rig.events[-1].kind is EventKind.RESET_REFUSED  # type: ignore[attr-defined]
    assert rig.step(FORWARD).is_zero()
    rig.distance = 0.0  # a new mission, fresh odometry
    assert rig.sup.reset(by="test").cleared == ("distance_limit",)
    assert not rig.step(FORWARD).is_zero()


def test_estop_acts_at_once_and_latches_until_reset() -> None:
    rig = Rig()
    _moving(rig)
    before = len(rig.esc.sent)
    rig.sup.estop("teleop", "space bar")
    assert len(rig.esc.sent) == before + 1 and rig.esc.sent[-1].is_zero()
    assert rig.sup.status().estop
    rig.run(2.0, FORWARD)
    assert rig.esc.sent[-1].is_zero()
    assert rig.sup.reset(["estop"], by="teleop").cleared == ("estop",)
    assert not rig.step(FORWARD).is_zero()


def test_reset_of_an_auto_trip_says_it_resumes_by_itself() -> None:
    rig = Rig()
    rig.fc.link = False
    rig.step(FORWARD)
    outcome = rig.sup.reset(["fc_link"])
    assert "resumes by itself" in outcome.refused["fc_link"]
    with pytest.raises(ValueError, match="unknown checks"):
        rig.sup.reset(["warp_drive"])


# -- malformed input --------------------------------------------------------------------
def test_nan_command_holds_is_counted_and_a_valid_one_recovers() -> None:
    rig = Rig()
    _moving(rig)
    assert rig.sup.submit(MotionCommand(vx=math.nan)) is False
    assert rig.step().is_zero()
    assert rig.sup.health.snapshot()["command_invalid"] == 1
    assert any("rejected command" in r for r in rig.sup.reasons)
    assert rig.sup.submit("full speed ahead") is False  # type: ignore[arg-type]
    assert rig.sup.health.snapshot()["command_invalid"] == 2
    _moving(rig)


def test_nan_and_garbage_scans_hold_counted_without_crashing() -> None:
    rig = Rig()
    _moving(rig)
    t = rig.clock.t
    rig.lidar.override = LaserScan(np.linspace(0, 6, 100), np.full(100, np.nan), t)
    assert rig.step(FORWARD).is_zero()
    assert rig.sup.health.snapshot()["scan_blind"] == 1
    rig.lidar.override = LaserScan(np.array([0.0, np.inf]), np.array([1.0, 1.0]), t)
    assert rig.step(FORWARD).is_zero()
    rig.lidar.override = object()  # type: ignore[assignment]
    assert rig.step(FORWARD).is_zero()
    assert rig.sup.health.snapshot()["scan_malformed"] == 2


def test_failing_sinks_and_checks_are_counted_and_never_move_the_rover() -> None:
    rig = Rig()

    def broken(_: object) -> None:
        raise RuntimeError("recorder gone")

    rig.sup._on_event = broken
    rig.sup._on_output = broken
    rig.fc.link = False
    assert rig.step(FORWARD).is_zero()
    counts = rig.sup.health.snapshot()
    assert counts["event_sink_error"] >= 1 and counts["output_sink_error"] >= 1
    rig.fc.link = True

    class Exploding:
        name = "exploding"
        rule = rig.sup.checks["fc_link"].rule

        def check(self, obs: object) -> None:
            raise ZeroDivisionError("oops")

    rig.sup.checks["exploding"] = Exploding()  # type: ignore[assignment]
    out = rig.run(RESUME + 0.1, FORWARD)
    assert out.is_zero() and rig.sup.health.snapshot()["check_error"] > 0


# -- read-outs and the thread ------------------------------------------------------------
def test_status_and_output_carry_what_the_other_parts_need() -> None:
    rig = Rig()
    rig.lidar.obstacles = [(1.5, 0.0)]
    out = rig.run(RESUME + 0.1, MotionCommand(vx=0.3, stamp=1.0, source_stamp=0.9))
    assert out.source_stamp == 0.9
    status = rig.sup.status()
    assert not status.halted and status.reasons == ()
    assert status.nearest_obstacle_m == pytest.approx(1.5)
    assert status.last_output is out


def test_turning_beside_a_wall_is_not_halted_but_moving_into_it_is() -> None:
    # 0.25 m from the centre: inside radius + margin (0.27 m), outside the body (0.22 m)
    rig = Rig()
    rig.lidar.obstacles = [(0.0, 0.25), (0.08, 0.24), (-0.08, 0.24)]
    turn = MotionCommand(yaw_rate=0.8)
    out = rig.run(RESUME + 0.1, turn)
    assert not rig.sup.halted and not out.is_zero()
    assert rig.step(MotionCommand(vy=0.2)).is_zero()  # toward the wall: halted
    assert "lidar_proximity" in rig.sup.reasons[0]


def test_status_gives_the_range_straight_ahead_for_the_success_rule() -> None:
    rig = Rig()
    rig.lidar.obstacles = [(0.9, 0.05), (0.4, 0.6)]  # ahead, and nearer but off to the side
    rig.step()
    status = rig.sup.status()
    assert status.forward_range_m == pytest.approx(0.9)
    assert status.nearest_obstacle_m == pytest.approx(math.hypot(0.4, 0.6))


def test_a_late_tick_holds_until_ticks_are_on_time_again() -> None:
    rig = Rig()
    _moving(rig)
    rig.clock.t += 1.9 * PERIOD  # 38 ms late: within the bound
    assert not rig.step(FORWARD).is_zero()
    rig.clock.t += 2.5 * PERIOD  # 50 ms late, on the supervisor's clock
    assert rig.step(FORWARD).is_zero()
    assert rig.sup.reasons == ("tick_timing: supervisor tick 50 ms late (limit 40 ms)",)
    out = rig.run(RESUME - 2 * PERIOD, FORWARD)  # on time again, but not yet for long enough
    assert out.is_zero() and rig.sup.halted
    _moving(rig)  # resumed by itself
    kinds = [(e.check, e.kind) for e in rig.sup.events() if e.check == "tick_timing"]
    assert kinds == [("tick_timing", EventKind.TRIP), ("tick_timing", EventKind.RESUME)]


def test_time_before_the_loop_starts_is_not_lateness() -> None:
    rig = Rig()
    rig.sup.tick()
    rig.clock.t += 10.0  # the firmware took its time between building and starting
    rig.sup.start()
    try:
        wait_until(lambda: len(rig.esc.sent) > 3, what="the loop's first ticks")
    finally:
        rig.sup.stop()
    assert "tick_timing" not in {e.check for e in rig.sup.events()}


def test_start_up_holds_until_every_input_is_present() -> None:
    clock = ManualClock(100.0)
    esc = FakeEsc(clock)
    lidar = FakeLidar(clock)
    lidar.override = None
    sup = Supervisor(CONFIG, esc, clock, lidar=lidar, fc=None, odometry=lambda: None)
    sup.submit(FORWARD)
    assert sup.tick().is_zero()
    assert any(r.startswith("odometry:") for r in sup.reasons)


def test_the_loop_runs_on_its_own_thread_and_stops_at_zero() -> None:
    clock = SystemClock()
    esc = FakeEsc(ManualClock(100.0))
    sent = threading.Event()

    class Signal(FakeEsc):
        def send(self, command: WheelCommand) -> None:
            super().send(command)
            if len(self.sent) > 5:
                sent.set()

    esc = Signal(ManualClock(100.0))
    relaxed = CONFIG.model_copy(
        update={"supervisor": CONFIG.supervisor.model_copy(update={"require_lidar": False})}
    )
    sup = Supervisor(relaxed, esc, clock, lidar=None, fc=None, odometry=None)
    with sup:
        assert sent.wait(10.0)
    assert esc.sent[-1].is_zero()
    with pytest.raises(RuntimeError):
        sup.start()
        sup.start()
    sup.stop()


# -- the property: nothing non-zero reaches the bus while a halt holds ---------------
finite = st.floats(-3.0, 3.0, allow_nan=False)
good = st.builds(MotionCommand, vx=finite, vy=finite, yaw_rate=finite)
# one step in 30 carries a malformed command, one in 10 none (sampled_from keeps the odds)
commands = st.tuples(good, st.sampled_from(["ok"] * 27 + ["nan", "inf"] + [None] * 3)).map(
    lambda c: c[0] if c[1] == "ok" else None if c[1] is None else MotionCommand(float(c[1]))
)
points = st.lists(st.tuples(st.floats(-0.9, 0.9), st.floats(-0.9, 0.9)), max_size=3)
steps = st.lists(
    st.tuples(
        commands,
        points,
        st.sampled_from([False] * 15 + [True]),  # the scan is stale
        st.sampled_from([0] * 40 + [1]),  # an ESC error appears
        st.sampled_from([False] * 20 + [True]),  # an operator reset
        st.sampled_from([PERIOD] * 8 + [0.1, 0.3, 0.6]),  # time to the next tick
    ),
    min_size=10,
    max_size=80,
)


def _must_halt(motion: tuple[float, float, float], obstacles: list[tuple[float, float]]) -> bool:
    """Independent oracle: a return in the plain corridor (no braking term) must halt."""
    vx, vy, wz = motion
    r = CONFIG.geometry.robot_radius_m + CONFIG.supervisor.corridor_margin_m
    speed = math.hypot(vx, vy)
    for x, y in obstacles:
        d = math.hypot(x, y)
        if d < CONFIG.lidar.min_range_m:
            continue
        if speed > 0.01:
            along = (x * vx + y * vy) / speed
            lateral = abs(y * vx - x * vy) / speed
            if 0 <= along <= r + CONFIG.supervisor.halt_distance_m and lateral <= r * 0.999:
                return True
        spin = CONFIG.geometry.robot_radius_m - CONFIG.supervisor.spin_tolerance_m
        if abs(wz) > 0.01 and d <= spin * 0.999:  # a turn sweeps only the body itself
            return True
    return False


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(steps)
def test_no_nonzero_command_reaches_the_bus_while_a_halt_holds(
    plan: list[tuple[MotionCommand | None, list[tuple[float, float]], bool, int, bool, float]],
) -> None:
    rig = Rig()
    for command, obstacles, stale, esc_error, reset, dt in plan:
        rig.lidar.obstacles = obstacles
        rig.lidar.stale = stale
        rig.esc.errors[0] += esc_error
        if reset:
            rig.sup.reset(by="property")
        if command is not None:
            rig.sup.submit(command)
        out = rig.sup.tick()
        assert rig.esc.sent[-1] is out
        assert all(abs(t) <= CAP + 1e-12 for t in out.throttle)
        if rig.sup.halted:
            assert out.is_zero(), rig.sup.reasons
        if not out.is_zero():
            motion = rig.sup._body_motion(out)
            assert not stale
            assert not _must_halt((motion.vx, motion.vy, motion.yaw_rate), obstacles)
        rig.clock.t += dt


def test_supervisor_feeds_the_recorder_events_outputs_and_each_scan_once(tmp_path: Path) -> None:
    rig = Rig()
    rec = Recorder(
        tmp_path / "m.mcap", CONFIG.recorder.model_copy(update={"fsync": False}), rig.clock
    )
    fixed = rig.lidar.scan()
    rig.lidar.override = fixed  # the same scan object for several ticks
    sup = Supervisor(
        CONFIG,
        rig.esc,
        rig.clock,
        lidar=rig.lidar,
        fc=rig.fc,
        odometry=lambda: Pose(stamp=rig.clock.t),
        on_event=rec.event,
        on_output=rec.wheel,
        on_scan=rec.scan,
    )
    sup.submit(FORWARD)
    for _ in range(3):
        sup.tick()
    rig.fc.link = False
    sup.tick()
    rec.close()
    back = list(read_recording(rec.path, kinds={SupervisorEvent, WheelCommand, LaserScan}))
    assert sum(isinstance(r, LaserScan) for r in back) == 1
    assert sum(isinstance(r, WheelCommand) for r in back) == 4
    events = [r for r in back if isinstance(r, SupervisorEvent)]
    assert [(e.check, e.kind) for e in events] == [("fc_link", EventKind.TRIP)]
