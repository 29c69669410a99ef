"""The bus supervisor and the device strings: backoff, fatal errors, options, registry."""

from __future__ import annotations

import can
import pytest
from support import ManualClock

from drivers.esc.can_link import Backoff, CanLink, bus_opener
from drivers.esc.dronecan_bus import DroneCanEscBus, throttle_to_raw
from drivers.esc.vesc_bus import VescEscBus
from hal.devicestring import DeviceStringError
from hal.interfaces import DeviceHealth
from hal.registry import build_device, parse_device
from rover_fw.config.schema import RoverConfig
from sim_hal.esc.faults import FaultPlan, faulty_opener


def test_backoff_doubles_to_its_cap_and_resets_after_a_stable_spell() -> None:
    backoff = Backoff(0.05, 0.3, stable_s=1.0)
    assert [backoff.failed(None) for _ in range(5)] == [0.05, 0.1, 0.2, 0.3, 0.3]
    assert backoff.failed(up_for=0.2) == 0.3  # failed again soon after opening: keep waiting
    assert backoff.failed(up_for=5.0) == 0.05  # it had worked for a while: start over
    with pytest.raises(ValueError, match="min_s <= max_s"):
        Backoff(1.0, 0.5)


def test_reopen_waits_out_the_backoff() -> None:
    clock = ManualClock(100.0)  # the link's monotonic(), moved by hand: no sleeping
    plan = FaultPlan().arm(opens=3)
    health = DeviceHealth()
    link = CanLink(
        faulty_opener(bus_opener("virtual", "link-backoff"), plan),
        health,
        retry_min_s=0.05,
        retry_max_s=1.0,
        monotonic=clock,
    )
    try:
        assert not link.up and health.snapshot()["bus_open_failed"] == 1
        assert link.send(can.Message(arbitration_id=1, data=b"\x00")) is False
        assert health.snapshot()["tx_while_down"] == 1
        # retries happen only once the (doubling) wait is over: 0.05, then 0.1, then 0.2
        for wait, failures in ((0.05, 2), (0.1, 3)):
            clock.t += wait * 0.9
            link.recv(0.0)
            assert health.snapshot()["bus_open_failed"] == failures - 1
            clock.t += wait * 0.2
            link.recv(0.0)
            assert health.snapshot()["bus_open_failed"] == failures
        clock.t += 0.21
        link.recv(0.0)
        assert link.up
        assert "bus_reopened" not in health.snapshot()  # first successful open is no reopen
        assert "cannot open bus" in (health.last_error or "")
    finally:
        link.close()
    assert not link.up
    assert link.recv(0.0) is None  # closed for good: no reopen


def test_a_backend_that_does_not_exist_is_a_configuration_error() -> None:
    with pytest.raises(can.CanInterfaceNotImplementedError):
        CanLink(bus_opener("no_such_interface", "x"), DeviceHealth())


def test_build_device_from_config_strings() -> None:
    config = RoverConfig()
    dronecan = build_device("esc", "dronecan:virtual:reg-dc?node_id=42", config=config)
    vesc = build_device("esc", "vesc:virtual:reg-vesc?ids=10,11,12,13", config=config)
    try:
        assert isinstance(dronecan, DroneCanEscBus) and dronecan.node_id == 42
        assert isinstance(vesc, VescEscBus) and vesc.controller_ids == (10, 11, 12, 13)
        assert dronecan.link.up and vesc.link.up
    finally:
        dronecan.close()
        vesc.close()


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("dronecan:virtual:x?nodeid=3", "unknown option(s) nodeid; dronecan accepts port, node_id"),
        ("dronecan:virtual:x?node_id=200", "node_id 200 is not in 1..127"),
        ("vesc:virtual:x?ids=1,2,3", "four distinct VESC ids"),
        ("vesc:virtual:x?ids=1,2,3,3", "four distinct VESC ids"),
        ("vesc:virtual:x?ids=1,2,3,255", "not in 0..254"),
        ("vesc:virtual:x?ids=a,b,c,d", "not four comma-separated integers"),
        ("vesc:virtual:x?port=5000", "port only applies to udp_multicast"),
        ("vesc:udp_multicast:239.74.163.2?port=0", "port 0 is not in 1..65535"),
    ],
)
def test_bad_device_strings_say_what_is_wrong(text: str, message: str) -> None:
    with pytest.raises(DeviceStringError) as err:
        build_device("esc", text, config=RoverConfig())
    assert message in str(err.value)


def test_dronecan_esc_indices_must_fit_rawcommand() -> None:
    config = RoverConfig.model_validate({"esc": {"wheel_ids": [0, 1, 2, 25]}})
    with pytest.raises(ValueError, match="0..19, got \\[25\\]"):
        build_device("esc", "dronecan:virtual:bad-ids", config=config)


def test_rawcommand_scaling_and_slots() -> None:
    assert [throttle_to_raw(t) for t in (1.0, -1.0, 0.5, 0.0, 1.5)] == [8191, -8191, 4096, 0, 8191]
    config = RoverConfig.model_validate({"esc": {"wheel_ids": [3, 1, 0, 5]}})
    with DroneCanEscBus.from_spec(
        parse_device("esc", "dronecan:virtual:slots"),
        config=config,
    ) as bus:
        # slot = ESC index; wheel_direction (1, -1, 1, -1) applied; unused slots zero
        assert bus.raw_command((0.5, 0.5, -1.0, 1.0)) == [-8191, -4096, 0, 4096, 0, -8191]


def test_vesc_erpm_scaling() -> None:
    config = RoverConfig.model_validate({"esc": {"vesc_pole_pairs": 7}})
    with VescEscBus.from_spec(
        parse_device("esc", "vesc:virtual:erpm"),
        config=config,
    ) as bus:
        assert [bus.erpm(w, 0.1) for w in range(4)] == [21000, -21000, 21000, -21000]
