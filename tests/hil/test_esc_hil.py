"""Both ESC drivers against their simulated nodes over every CAN backend this machine has.

python-can style: the same checks run over ``virtual`` (in-process), ``udp_multicast``
(inside a network namespace the fixture makes and deletes) and ``socketcan`` (a vcan
in that namespace, skipped where the kernel has no vcan). Every wait is a bounded
poll; nothing asserts how fast something happened.
"""

from __future__ import annotations

import itertools
import statistics
from collections.abc import Iterator

import pytest
from support import wait_until
from support.esc_bench import BACKENDS, EscBench, Protocol, Wires, WireUnavailableError

from rover_fw.config.schema import RoverConfig
from sim_hal.esc import MotorParams, SimEscParams, rover_motor_rpm

PROTOCOLS: tuple[Protocol, ...] = ("dronecan", "vesc")
THROTTLE = (0.1, 0.2, -0.1, 0.05)
RATE_HZ = 50.0


def _config() -> RoverConfig:
    return RoverConfig.model_validate(
        {
            "esc": {
                "command_rate_hz": RATE_HZ,
                "telemetry_timeout_s": 0.3,
                "command_hold_s": 0.4,
                "bus_retry_min_s": 0.02,
                "bus_retry_max_s": 0.2,
            }
        }
    )


def _params(config: RoverConfig, noise: float = 0.0) -> SimEscParams:
    return SimEscParams.from_config(
        config,
        motor=MotorParams(
            max_motor_rpm=config.geometry.max_motor_rpm, time_constant_s=0.05, rpm_noise_std=noise
        ),
        status_rate_hz=25.0,
        command_timeout_s=0.25,
        seed=7,
    )


@pytest.fixture(scope="module", params=BACKENDS)
def wires(request: pytest.FixtureRequest) -> Iterator[Wires]:
    try:
        made = Wires(request.param).setup()
    except WireUnavailableError as exc:
        pytest.skip(f"{request.param}: {exc}")
    yield made
    made.close()


@pytest.fixture(params=PROTOCOLS)
def bench(request: pytest.FixtureRequest, wires: Wires) -> Iterator[EscBench]:
    config = _config()
    with EscBench(request.param, wires.new(), config, _params(config)) as made:
        yield made


def _settled(bench: EscBench, throttle: tuple[float, float, float, float]) -> bool:
    expected = bench.expected_motor_rpm(throttle)
    rpms = bench.node.motor_rpms()
    return all(abs(rpms[i] - rpm) <= 0.02 * abs(rpm) + 5 for i, rpm in expected.items())


def test_commands_arrive_at_the_configured_rate(bench: EscBench) -> None:
    esc_id = bench.config.esc.wheel_ids[0]
    bench.drive(THROTTLE)
    stamps = wait_until(
        lambda: (s := bench.node.command_times(esc_id)) and len(s) >= 40 and s,
        what="40 commands at the node",
    )
    intervals = [b - a for a, b in itertools.pairwise(stamps)]
    period = 1.0 / RATE_HZ
    # the median shrugs off scheduling hiccups; the count can never exceed the rate
    assert 0.7 * period <= statistics.median(intervals) <= 1.5 * period
    span = stamps[-1] - stamps[0]
    assert len(stamps) - 1 <= span * RATE_HZ * 1.2 + 3


def test_wheels_follow_with_signs_and_scaling(bench: EscBench) -> None:
    bench.drive(THROTTLE)
    expected = bench.expected_motor_rpm(THROTTLE)
    # DroneCAN quantises to 1/8191 of full scale, VESC to one ERPM
    step = bench.config.geometry.max_motor_rpm / 8191 if bench.protocol == "dronecan" else 1.0
    wait_until(
        lambda: all(abs(bench.node.target_rpm(i) - rpm) <= step for i, rpm in expected.items()),
        what="every setpoint at the node",
    )
    wait_until(lambda: _settled(bench, THROTTLE), what="motors at their setpoints")
    # the mounting signs: ESC 1 and 3 turn backwards to drive the rover forward
    assert bench.node.motor_rpm(1) < 0 < bench.node.motor_rpm(0)
    forward = rover_motor_rpm(bench.node, bench.config.esc)
    max_rpm = bench.config.geometry.max_motor_rpm
    for rpm, throttle in zip(forward, THROTTLE, strict=True):
        assert rpm == pytest.approx(throttle * max_rpm, rel=0.03, abs=5)


def test_telemetry_decodes_what_the_node_sent(bench: EscBench) -> None:
    bench.drive(THROTTLE)
    wait_until(lambda: _settled(bench, THROTTLE), what="motors at their setpoints")
    esc = bench.config.esc
    vesc = bench.protocol == "vesc"

    def matches() -> bool:
        telemetry = bench.driver.telemetry()
        for wheel, (esc_id, direction) in enumerate(
            zip(esc.wheel_ids, esc.wheel_direction, strict=True)
        ):
            got, sent = telemetry[wheel], bench.node.published(esc_id)
            if got is None or sent is None:
                return False
            checks = (
                (got.rpm, sent.rpm * direction, 2.0),
                (got.voltage, sent.voltage, 0.06 if vesc else 0.02),
                (got.current, sent.current_in, 0.06 if vesc else 0.01),
                (got.temperature_c, sent.temperature_c, 0.06 if vesc else 0.2),
            )
            if any(abs(a - b) > tol for a, b, tol in checks):
                return False
        return True

    wait_until(matches, what="driver telemetry equal to the node's last statuses")
    for sample in bench.driver.telemetry():
        assert sample is not None
        assert 20.0 < sample.voltage < 25.0
        assert 0.0 < sample.current < 10.0
        assert 20.0 < sample.temperature_c < 60.0
        assert sample.error_count == 0


def test_error_counts_reach_their_wheel(bench: EscBench) -> None:
    bench.drive(THROTTLE)
    wheel = 2
    bench.node.report_errors(bench.config.esc.wheel_ids[wheel], 3)
    telemetry = wait_until(
        lambda: (
            (t := bench.driver.telemetry())[wheel] is not None and t[wheel].error_count == 3 and t
        ),
        what="error count 3 on the rear-left wheel",
    )
    assert [t.error_count for t in telemetry if t is not None] == [0, 0, 3, 0]


def test_telemetry_times_out_to_none_and_comes_back(bench: EscBench) -> None:
    bench.drive(THROTTLE)
    wait_until(lambda: all(bench.driver.telemetry()), what="telemetry from all four ESCs")
    bench.node.set_telemetry(False)
    wait_until(lambda: not any(bench.driver.telemetry()), what="every wheel timed out")
    wait_until(
        lambda: bench.driver.health.snapshot().get("telemetry_timeout") == 4,
        what="one timeout counted per wheel",
    )
    bench.node.set_telemetry(True)
    wait_until(lambda: all(bench.driver.telemetry()), what="telemetry back on all wheels")


def test_node_stops_the_wheels_when_commands_stop(bench: EscBench) -> None:
    bench.drive(THROTTLE)
    wait_until(lambda: _settled(bench, THROTTLE), what="motors at their setpoints")
    bench.stop_loop()
    bench.driver.close()  # the driver is gone: no more frames on the bus
    wait_until(
        lambda: all(rpm == 0.0 for rpm in bench.node.motor_rpms().values()), what="wheels stopped"
    )
    assert bench.node.health.snapshot()["command_timeout"] == 4


def test_driver_sends_zero_once_the_control_loop_dies(bench: EscBench) -> None:
    bench.drive(THROTTLE)
    wait_until(lambda: _settled(bench, THROTTLE), what="motors at their setpoints")
    bench.stop_loop()  # send() is no longer called, the driver keeps transmitting
    wait_until(
        lambda: all(rpm == 0.0 for rpm in bench.node.motor_rpms().values()), what="wheels stopped"
    )
    assert bench.driver.health.snapshot()["command_hold_expired"] == 1
    assert "command_timeout" not in bench.node.health.snapshot()  # zero commands kept coming


def _recovered(bench: EscBench, counter: str) -> None:
    before = bench.node.commands_received
    wait_until(lambda: bench.driver.health.snapshot().get(counter), what=f"{counter} counted")
    wait_until(lambda: bench.driver.health.snapshot().get("bus_reopened"), what="the bus reopened")
    wait_until(lambda: bench.node.commands_received > before + 20, what="commands flowing again")
    reopened_at = bench.driver.clock.now()
    wait_until(
        lambda: all(t is not None and t.stamp > reopened_at for t in bench.driver.telemetry()),
        what="fresh telemetry after the reopen",
    )
    assert bench.driver.link.up


def test_send_errors_are_reported_and_the_bus_reopened(bench: EscBench) -> None:
    bench.drive(THROTTLE)
    wait_until(lambda: all(bench.driver.telemetry()), what="telemetry from all four ESCs")
    bench.plan.arm(sends=3)
    _recovered(bench, "tx_error")
    assert bench.plan.injected["send"] == 3
    assert bench.driver.health.last_error is not None


def test_bus_off_and_failed_reopens_are_recovered_from(bench: EscBench) -> None:
    bench.drive(THROTTLE)
    wait_until(lambda: all(bench.driver.telemetry()), what="telemetry from all four ESCs")
    bench.plan.arm(bus_off=1, opens=2)  # the controller goes bus-off, the device is slow back
    _recovered(bench, "bus_off")
    health = bench.driver.health.snapshot()
    assert health["bus_open_failed"] == 2
    assert health["error_frame"] == 1
    assert bench.plan.opened == 2  # the first open and the one that worked


def test_receive_errors_are_reported_and_the_bus_reopened(bench: EscBench) -> None:
    bench.drive(THROTTLE)
    wait_until(lambda: all(bench.driver.telemetry()), what="telemetry from all four ESCs")
    bench.plan.arm(recvs=1)
    _recovered(bench, "rx_error")
