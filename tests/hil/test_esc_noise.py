"""Foreign and malformed traffic on the ESC bus is ignored and counted, telemetry survives.

A real candump log (a heating appliance's UDS traffic, not ESCs) is replayed onto
the wire while both drivers run against their nodes; then hand-made garbage:
wrong lengths, bad DroneCAN tail bytes and CRCs in multi-frame transfers, VESC
frames with unknown commands, wrong lengths and foreign controller ids. Each
test ends by sending one well-formed frame of the kind it corrupted, to show the
path that rejected the garbage would have accepted the real thing.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path

import can
import dronecan
import pytest
from dronecan import transport
from support import wait_until
from support.esc_bench import EscBench, Protocol

from drivers.esc import vesc_protocol as vp
from drivers.esc.can_link import bus_opener
from drivers.esc.candump import read_candump
from rover_fw.config.schema import RoverConfig
from sim_hal.esc import MotorParams, SimEscParams

THROTTLE = (0.1, 0.1, 0.1, 0.1)
LOG = "can/open3e_viessmann_candump.log"
NOISE_NODE = 30  # a DroneCAN node id nobody else uses


def _config() -> RoverConfig:
    return RoverConfig.model_validate({"esc": {"telemetry_timeout_s": 0.5}})


def _params(config: RoverConfig, esc_ids: tuple[int, ...]) -> SimEscParams:
    motor = MotorParams(max_motor_rpm=config.geometry.max_motor_rpm, time_constant_s=0.05)
    return SimEscParams(esc_ids=esc_ids, motor=motor, status_rate_hz=25.0, seed=3)


@pytest.fixture
def channel(request: pytest.FixtureRequest) -> str:
    """A virtual bus of this test's own: the bench and the noise source share it."""
    return f"esc-noise-{request.node.name}"


def _bench(protocol: Protocol, channel: str, esc_ids: tuple[int, ...] = (0, 1, 2, 3)) -> EscBench:
    config = _config()
    return EscBench(protocol, bus_opener("virtual", channel), config, _params(config, esc_ids))


def _count(bench: EscBench, name: str, value: int) -> None:
    wait_until(
        lambda: bench.driver.health.snapshot().get(name, 0) == value,
        what=f"{name} == {value} (have {bench.driver.health.snapshot()})",
    )


@pytest.mark.parametrize("protocol", ["dronecan", "vesc"])
def test_real_candump_replay_is_ignored_without_losing_telemetry(
    protocol: Protocol, channel: str, shared_data: Path
) -> None:
    frames = list(read_candump(shared_data / LOG))
    with _bench(protocol, channel) as bench:
        bench.drive(THROTTLE)
        wait_until(lambda: all(bench.driver.telemetry()), what="telemetry from all four ESCs")
        before = bench.driver.health.snapshot()["telemetry"]
        lost: list[int] = []
        done = threading.Event()

        def watch() -> None:
            while not done.is_set():
                lost.extend(w for w, t in enumerate(bench.driver.telemetry()) if t is None)
                time.sleep(0.01)

        watcher = threading.Thread(target=watch, daemon=True)
        watcher.start()
        with can.Bus(interface="virtual", channel=channel) as noise:
            for start in range(0, len(frames), 100):  # ~6500 frames in about a second
                for frame in frames[start : start + 100]:
                    noise.send(frame)
                time.sleep(0.015)
        _count(bench, "foreign_frame" if protocol == "dronecan" else "not_extended", len(frames))
        done.set()
        watcher.join()
        assert lost == []
        assert bench.driver.health.snapshot()["telemetry"] > before
        assert all(bench.driver.telemetry())


def _status_frames(esc_index: int, transfer_id: int, rpm: int = -1234) -> list[transport.Frame]:
    status = dronecan.uavcan.equipment.esc.Status(
        error_count=1,
        voltage=22.5,
        current=2.0,
        temperature=300.15,
        rpm=rpm,
        power_rating_pct=10,
        esc_index=esc_index,
    )
    transfer = transport.Transfer(
        payload=status, source_node_id=NOISE_NODE, transfer_id=transfer_id, transfer_priority=20
    )
    return transfer.to_frames()


def _send(bus: can.BusABC, frames: list[transport.Frame]) -> None:
    for frame in frames:
        bus.send(
            can.Message(arbitration_id=frame.message_id, is_extended_id=True, data=frame.bytes)
        )


def test_dronecan_garbage_is_counted_and_never_becomes_telemetry(channel: str) -> None:
    # the node serves ESC 0..2 only, so the rear-right wheel (ESC 3) has no telemetry
    with _bench("dronecan", channel, esc_ids=(0, 1, 2)) as bench:
        bench.drive(THROTTLE)
        wait_until(lambda: all(bench.driver.telemetry()[:3]), what="telemetry from ESC 0..2")
        with can.Bus(interface="virtual", channel=channel) as noise:
            for tid in range(5):  # multi-frame transfers whose CRC does not match
                frames = _status_frames(3, tid)
                assert len(frames) > 1
                frames[0].bytes[0] ^= 0xFF
                _send(noise, frames)
            for tid in range(5, 10):  # the second frame's toggle bit flipped
                frames = _status_frames(3, tid)
                frames[1].bytes[-1] ^= 0x20
                _send(noise, frames)
            for tid in range(10, 15):  # a single-frame transfer far too short for esc.Status
                first = _status_frames(3, tid)[0]
                short = transport.Frame(
                    first.message_id, bytes(first.bytes[2:5]) + bytes([0xC0 | tid])
                )
                _send(noise, [short])
            for data in (b"", b"", b"", bytes(12), bytes(12)):  # no tail byte / too long
                noise.send(can.Message(arbitration_id=0x1404_0A1E, is_extended_id=True, data=data))
            for _ in range(2):
                noise.send(
                    can.Message(
                        arbitration_id=0x1404_0A1E, is_extended_id=True, is_remote_frame=True, dlc=8
                    )
                )
            for ident in (0x123, 0x7FF, 0x000, 0x690):  # 11-bit frames: not DroneCAN at all
                noise.send(
                    can.Message(arbitration_id=ident, is_extended_id=False, data=b"\x01\x02")
                )
            _send(noise, _status_frames(9, 16))  # a well-formed status for an ESC we do not have
            _count(bench, "bad_transfer", 15)
            _count(bench, "bad_frame", 7)
            _count(bench, "foreign_frame", 4)
            _count(bench, "unknown_esc_index", 1)
            assert bench.driver.telemetry()[3] is None
            assert all(bench.driver.telemetry()[:3])

            _send(noise, _status_frames(3, 20, rpm=-1234))  # now a good one for ESC 3
            wheel3 = wait_until(lambda: bench.driver.telemetry()[3], what="telemetry for ESC 3")
        assert wheel3.rpm == 1234.0  # wheel 3 is mounted reversed (direction -1)
        assert wheel3.voltage == pytest.approx(22.5, abs=0.02)
        assert wheel3.temperature_c == pytest.approx(27.0, abs=0.2)
        assert wheel3.error_count == 1


def test_vesc_garbage_is_counted_and_never_becomes_telemetry(channel: str) -> None:
    # the node serves controllers 0..2 only, so the rear-right wheel (controller 3) is silent
    with _bench("vesc", channel, esc_ids=(0, 1, 2)) as bench:
        bench.drive(THROTTLE)
        wait_until(lambda: all(bench.driver.telemetry()[:3]), what="telemetry from VESC 0..2")
        good_1 = vp.encode_status_1(3, -7000, 3.0, -0.2)
        with can.Bus(interface="virtual", channel=channel) as noise:
            for _ in range(3):  # STATUS_1 from controller 3 one byte short
                noise.send(_with_data(good_1, bytes(good_1.data[:7])))
            for _ in range(2):  # STATUS_4 from controller 0 (which is alive) two bytes long
                noise.send(_with_data(vp.encode_status_4(0, 30, 30, 1, 0), b"\x01\x02"))
            for packet in (100, 101, 200, 0x1FFF):  # no such VESC packet
                noise.send(can.Message(arbitration_id=(packet << 8) | 1, data=bytes(8)))
            for cid in (77, 78):  # a well-formed status from a controller we do not drive
                noise.send(vp.encode_status_1(cid, 1000, 1.0, 0.1))
            for ident in (0x680, 0x690, 0x001, 0x7FF, 0x109):
                noise.send(can.Message(arbitration_id=ident, is_extended_id=False, data=bytes(8)))
            for _ in range(2):
                noise.send(can.Message(arbitration_id=0x0903, is_remote_frame=True, dlc=8))
            _count(bench, "bad_length", 5)
            _count(bench, "unknown_command", 4)
            _count(bench, "unknown_controller", 2)
            _count(bench, "not_extended", 5)
            _count(bench, "remote_frame", 2)
            assert bench.driver.telemetry()[3] is None
            wait_until(
                lambda: (t := bench.driver.telemetry()[0]) is not None and t.error_count == 2,
                what="the two rejected frames counted on wheel 0",
            )

            noise.send(good_1)  # now a good STATUS_1 from controller 3
            wheel3 = wait_until(lambda: bench.driver.telemetry()[3], what="telemetry for VESC 3")
        assert wheel3.rpm == pytest.approx(7000 / bench.config.esc.vesc_pole_pairs)
        assert wheel3.error_count == 3


def _with_data(msg: can.Message, data: bytes) -> can.Message:
    return can.Message(arbitration_id=msg.arbitration_id, is_extended_id=True, data=data)


def _node_statuses(bus: can.BusABC, source: int, count: int) -> list[object]:
    """Decode the next ``count`` NodeStatus broadcasts from node ``source`` (bounded wait)."""
    found: list[object] = []

    def collect() -> bool:
        msg = bus.recv(0.1)
        dtid = dronecan.uavcan.protocol.NodeStatus.default_dtid
        if (
            msg is not None
            and msg.is_extended_id
            and msg.arbitration_id & 0x7F == source
            and (msg.arbitration_id >> 8) & 0xFFFF == dtid
        ):
            transfer = transport.Transfer()
            transfer.from_frames([transport.Frame(msg.arbitration_id, msg.data)])
            found.append(transfer.payload)
        return len(found) >= count

    wait_until(collect, what=f"{count} NodeStatus from node {source}", timeout=5.0, interval=0)
    return found


def test_both_dronecan_nodes_send_a_node_status_heartbeat(channel: str) -> None:
    with (
        _bench("dronecan", channel) as bench,
        can.Bus(interface="virtual", channel=channel) as sniffer,
    ):
        bench.drive(THROTTLE)
        ours = _node_statuses(sniffer, bench.config.esc.node_id, 1)
        bench.node.report_errors(0, 1)
        sims = _node_statuses(sniffer, 20, 2)
    operational = dronecan.uavcan.protocol.NodeStatus().MODE_OPERATIONAL
    warning = dronecan.uavcan.protocol.NodeStatus().HEALTH_WARNING
    assert len(ours) == 1 and ours[0].mode == operational
    assert len(sims) == 2 and sims[-1].health == warning  # the sim node reports its errors
