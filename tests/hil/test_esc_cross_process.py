"""The driver in this process, the sim ESC node in another, over ``udp_multicast``.

Both ends sit in a network namespace the test makes: the node process is started
with ``ip netns exec``, the driver's socket is opened with this thread switched
into the namespace. The node prints its motor state as JSON lines; the test reads
them with deadlines and ends the process itself.
"""

from __future__ import annotations

import json
import queue
import subprocess
import sys
import threading
from collections.abc import Iterator
from typing import Any

import pytest
from support import wait_until
from support.esc_bench import UDP_GROUP

from drivers.esc.can_link import CanLink
from drivers.esc.dronecan_bus import DroneCanEscBus
from drivers.esc.vesc_bus import VescEscBus
from hal.interfaces import DeviceHealth
from hal.types import WheelCommand
from rover_fw.config.schema import RoverConfig
from sim_hal.esc.netns import NetNamespace

PORT = 43150
THROTTLE = (0.1, 0.1, 0.1, 0.1)


@pytest.fixture(scope="module")
def netns() -> Iterator[NetNamespace]:
    reason = NetNamespace.unavailable()
    if reason:
        pytest.skip(reason)
    with NetNamespace() as ns:
        yield ns


class NodeProcess:
    """``python -m sim_hal.esc`` inside the namespace, its reports collected by a thread."""

    def __init__(self, ns: NetNamespace, protocol: str, port: int) -> None:
        argv = [
            sys.executable, "-m", "sim_hal.esc", "--protocol", protocol,
            "--interface", "udp_multicast", "--channel", UDP_GROUP, "--port", str(port),
            "--duration", "30", "--time-constant", "0.05", "--report-hz", "20",
        ]  # fmt: skip
        self.proc = subprocess.Popen(
            ns.exec_argv(argv), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        self.reports: queue.Queue[dict[str, Any]] = queue.Queue()
        self.latest: dict[str, Any] = {}
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.reports.put(json.loads(line))

    def report(self) -> dict[str, Any]:
        """The newest report so far (empty before the first)."""
        while not self.reports.empty():
            self.latest = self.reports.get_nowait()
        return self.latest

    def close(self) -> str:
        self.proc.terminate()
        try:
            _, err = self.proc.communicate(timeout=5)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            _, err = self.proc.communicate(timeout=5)
        return err


@pytest.mark.parametrize("protocol", ["dronecan", "vesc"])
def test_driver_and_node_in_two_processes(netns: NetNamespace, protocol: str) -> None:
    config = RoverConfig()
    port = PORT + (protocol == "vesc")
    node = NodeProcess(netns, protocol, port)
    link = CanLink(
        netns.opener("udp_multicast", UDP_GROUP, port=port, fd=False),
        DeviceHealth(),
        name=f"{protocol} cross-process",
    )
    bus_type = DroneCanEscBus if protocol == "dronecan" else VescEscBus
    driver = bus_type(link, config.esc, config.geometry)
    stop = threading.Event()

    def control_loop() -> None:
        while not stop.wait(0.02):
            driver.send(WheelCommand(THROTTLE))

    loop = threading.Thread(target=control_loop, daemon=True)
    loop.start()
    try:
        max_rpm = config.geometry.max_motor_rpm
        expected = {
            str(i): t * d * max_rpm
            for i, d, t in zip(
                config.esc.wheel_ids, config.esc.wheel_direction, THROTTLE, strict=True
            )
        }
        report = wait_until(
            lambda: (
                (r := node.report()).get("rpm")
                and all(abs(r["rpm"][k] - v) < 0.03 * abs(v) for k, v in expected.items())
                and r
            ),
            what=f"the {protocol} node process turning its motors",
            timeout=15.0,
        )
        assert report["commands"] > 0
        telemetry = wait_until(
            lambda: (
                (t := driver.telemetry())
                and all(s is not None and abs(s.rpm - 0.1 * max_rpm) < 100 for s in t)
                and t
            ),
            what="telemetry from the other process",
        )
        assert all(20.0 < s.voltage < 25.0 for s in telemetry)
        stop.set()
        loop.join()
        driver.close()
        wait_until(
            lambda: (r := node.report()).get("rpm") and not any(r["rpm"].values()),
            what="the node process stopping its wheels after the driver went away",
        )
    finally:
        stop.set()
        driver.close()
        err = node.close()
    assert "Traceback" not in err, err
