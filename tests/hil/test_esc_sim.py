"""The simulated ESCs themselves: motor dynamics, seeding, fault hooks, the node CLI."""

from __future__ import annotations

import math

import numpy as np
import pytest
from support import wait_until
from support.esc_bench import EscBench

from drivers.esc.can_link import bus_opener
from rover_fw.config.schema import RoverConfig
from sim_hal.esc import MotorParams, SimEscParams, rover_motor_rpm
from sim_hal.esc.__main__ import main as node_cli
from sim_hal.esc.motor import Motor
from sim_hal.esc.netns import isolated_network


def _motor(seed: int = 0, **params: float) -> Motor:
    return Motor(MotorParams(**params), np.random.default_rng(seed))


def test_speed_follows_a_first_order_response() -> None:
    motor = _motor(time_constant_s=0.2, rpm_noise_std=0.0)
    motor.target_rpm = 3000.0
    for _ in range(40):  # 0.2 s in 5 ms steps: one time constant
        motor.step(0.005)
    assert motor.rpm == pytest.approx(3000.0 * (1 - math.exp(-1)), rel=1e-9)
    for _ in range(400):
        motor.step(0.005)
    assert motor.rpm == pytest.approx(3000.0 * (1 - math.exp(-11)), rel=1e-9)


def test_a_stopped_motor_rests_at_exactly_zero() -> None:
    motor = _motor(rpm_noise_std=50.0)
    motor.target_rpm = 2000.0
    for _ in range(200):
        motor.step(0.01)
    motor.target_rpm = 0.0
    for _ in range(300):
        motor.step(0.01)
    assert motor.rpm == 0.0
    assert motor.state().current_in == MotorParams().idle_current_a


def test_noise_is_seeded() -> None:
    def run(seed: int) -> list[float]:
        motor = _motor(seed, rpm_noise_std=30.0)
        motor.target_rpm = 5000.0
        trace = []
        for _ in range(100):
            motor.step(0.01)
            trace.append(motor.rpm)
        return trace

    assert run(1) == run(1)
    assert run(1) != run(2)


def test_electrical_model_is_plausible() -> None:
    motor = _motor(rpm_noise_std=0.0, thermal_time_constant_s=1.0)
    idle = motor.state()
    motor.target_rpm = 15000.0
    for _ in range(500):
        motor.step(0.01)
    busy = motor.state()
    assert busy.current_in > idle.current_in
    assert busy.voltage < idle.voltage <= MotorParams().battery_voltage
    assert busy.temperature_c > idle.temperature_c == MotorParams().ambient_c
    assert busy.duty == pytest.approx(0.5, abs=0.01)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"esc_ids": (1, 1)}, "distinct"),
        ({"status_rate_hz": 0.0}, "status_rate_hz must be > 0"),
    ],
)
def test_bad_node_params_are_refused(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        SimEscParams(**kwargs)
    with pytest.raises(ValueError, match="time_constant_s must be > 0"):
        MotorParams(time_constant_s=0.0)


@pytest.mark.parametrize("protocol", ["dronecan", "vesc"])
def test_dropped_frames_thin_the_traffic_but_the_wheels_still_turn(protocol: str) -> None:
    config = RoverConfig()
    params = SimEscParams.from_config(
        config, motor=MotorParams(time_constant_s=0.05), status_rate_hz=25.0, seed=5
    )
    with EscBench(protocol, bus_opener("virtual", f"drop-{protocol}"), config, params) as bench:
        bench.drive((0.1, 0.1, 0.1, 0.1))
        bench.node.drop_frames(0.3)
        forward = wait_until(
            lambda: (
                (r := rover_motor_rpm(bench.node, config.esc))
                and all(abs(v - 3000.0) < 100 for v in r)
                and r
            ),
            what="wheels at speed through a lossy bus",
        )
        assert len(forward) == 4
        wait_until(lambda: bench.node.loss.dropped > 50, what="frames dropped")
        wait_until(lambda: any(bench.driver.telemetry()), what="some telemetry through the loss")
        bench.node.drop_frames(1.0)  # the node is cut off: no statuses, no commands
        wait_until(lambda: not any(bench.driver.telemetry()), what="telemetry lost")
        wait_until(
            lambda: all(v == 0.0 for v in bench.node.motor_rpms().values()),
            what="wheels stopped without commands",
        )
    with pytest.raises(ValueError, match="not in \\[0, 1\\]"):
        bench.node.drop_frames(1.5)


def test_node_cli_refuses_multicast_on_the_host_network(capsys: pytest.CaptureFixture) -> None:
    if isolated_network():
        pytest.skip("this process already runs in an isolated namespace")
    argv = ["--protocol", "vesc", "--interface", "udp_multicast", "--channel", "239.74.163.2"]
    assert node_cli([*argv, "--duration", "1"]) == 2
    assert "refusing udp_multicast" in capsys.readouterr().err
    assert node_cli(["--protocol", "vesc", "--interface", "virtual", "--channel", "x",
                     "--duration", "0"]) == 2  # fmt: skip
    assert "--duration 0.0 must be in (0, 600]" in capsys.readouterr().err


def test_node_cli_runs_on_a_virtual_bus_and_reports(capsys: pytest.CaptureFixture) -> None:
    argv = ["--protocol", "dronecan", "--interface", "virtual", "--channel", "cli-run"]
    assert node_cli([*argv, "--duration", "0.3", "--report-hz", "20"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) >= 2
    assert '"rpm": {"0": 0.0, "1": 0.0, "2": 0.0, "3": 0.0}' in lines[-1]
