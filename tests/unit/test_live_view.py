"""The live view: the recorder's channels over Foxglove WebSocket, on loopback only."""

from __future__ import annotations

import json
import math
import socket
import time
from pathlib import Path

import numpy as np
import pytest
from support import ManualClock
from support.live import LiveClient

from hal.types import LaserScan, Pose
from rover_fw.config.schema import LiveView as LiveViewSettings
from rover_fw.config.schema import Recorder as RecorderSettings
from rover_fw.config.schema import RoverConfig
from rover_fw.runtime.live_view import LiveView, LiveViewError
from rover_fw.runtime.recorder import Recorder, mission_recorder
from rover_fw.runtime.report import MapLayer

LOOPBACK = LiveViewSettings(enabled=True, host="127.0.0.1", port=0, backlog=64)
SETTINGS = RecorderSettings(fsync=False, flush_interval_s=0.05, queue_size=100_000)


def _scan(t: float) -> LaserScan:
    angles = np.linspace(-math.pi, math.pi, 180, endpoint=False)
    return LaserScan(angles, np.full(180, 2.0), t)


def _client(view: LiveView, topics: set[str]) -> LiveClient:
    client = LiveClient(view.url)
    client.wait_for_channels(topics)
    client.subscribe(topics)
    time.sleep(0.3)  # the server takes the subscription on its own thread
    return client


def _listening_address(port: int) -> str:
    """The local address of the TCP listener on ``port`` (Linux /proc/net/tcp)."""
    for line in Path("/proc/net/tcp").read_text().splitlines()[1:]:
        local, _, state = line.split()[1:4]
        address, hex_port = local.split(":")
        if int(hex_port, 16) == port and state == "0A":  # LISTEN
            return socket.inet_ntoa(bytes.fromhex(address)[::-1])
    raise AssertionError(f"nothing listens on {port}")


def test_a_client_receives_the_recorded_channels_as_they_are_written(tmp_path: Path) -> None:
    view = LiveView(LOOPBACK)
    port = view.port
    rec = Recorder(tmp_path / "m.mcap", SETTINGS, ManualClock(10.0, 0.001), live=view)
    with _client(view, {"/odometry", "/lidar", "/tf"}) as client:
        assert _listening_address(port) == "127.0.0.1"  # the configured address, nothing else
        rec.pose(Pose(x=1.5, stamp=10.0))
        rec.scan(_scan(10.05))
        got: dict[str, list[dict]] = {}
        deadline = time.monotonic() + 10
        while len(got) < 3 and time.monotonic() < deadline:
            message = client.read(0.5)
            if message is not None:
                got.setdefault(message[0], []).append(json.loads(message[2]))
    rec.close()
    assert got["/odometry"][0]["pose"]["position"]["x"] == 1.5
    assert got["/lidar"][0]["frame_id"] == "lidar"
    assert {t["child_frame_id"] for t in got["/tf"][0]["transforms"]} >= {"base_link", "lidar"}
    assert client.channels["/lidar"]["schemaName"] == "foxglove.LaserScan"


def test_a_late_client_gets_the_map_again() -> None:
    view = LiveView(LOOPBACK)
    rec = Recorder(None, SETTINGS, ManualClock(10.0, 0.001), live=view)
    rec.map(MapLayer(np.eye(4, dtype=bool), 0.05, (0.0, 0.0), target_xy=(0.1, 0.1)))
    time.sleep(0.3)  # written before anyone listened
    with _client(view, {"/map", "/scene"}) as client:
        seen: set[str] = set()
        deadline = time.monotonic() + 10
        while seen != {"/map", "/scene"} and time.monotonic() < deadline:
            message = client.read(0.5)
            if message is not None:
                seen.add(message[0])
    rec.close()
    assert seen == {"/map", "/scene"}


def test_a_stuck_or_vanished_client_never_slows_the_recorder() -> None:
    view = LiveView(LOOPBACK)
    rec = Recorder(None, SETTINGS, ManualClock(10.0, 0.001), live=view)
    gone = _client(view, {"/lidar"})
    gone.ws.socket.close()  # vanishes without a goodbye
    n = 1000
    slowest = 0.0
    with _client(view, {"/lidar", "/odometry", "/tf"}):  # subscribed, never reads
        for i in range(n):
            t0 = time.perf_counter()
            assert rec.scan(_scan(10.0 + i * 0.01))
            assert rec.pose(Pose(x=0.001 * i, stamp=10.0 + i * 0.01))
            slowest = max(slowest, time.perf_counter() - t0)
        deadline = time.monotonic() + 60
        while rec.stats().written.get("/lidar", 0) < n and time.monotonic() < deadline:
            time.sleep(0.05)
        rec.close()
    assert rec.stats().written["/lidar"] == n and rec.stats().dropped == {}
    assert slowest < 0.05  # a queue put each, whatever the clients do
    assert view.sent >= 3 * n


def test_a_busy_port_is_an_error_and_the_mission_goes_on_without_the_view(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    first = LiveView(LOOPBACK)
    try:
        taken = LOOPBACK.model_copy(update={"port": first.port})
        with pytest.raises(LiveViewError, match=f"127.0.0.1:{first.port}"):
            LiveView(taken)
        config = RoverConfig.model_validate(
            {"recorder": {"fsync": False}, "live_view": taken.model_dump()}
        )
        rec = mission_recorder(
            config, ManualClock(1.0, 0.001), target="t", folder=tmp_path, metadata={}
        )
        assert rec is not None and rec.live is None and rec.path is not None
        rec.close()
        assert "goes on without it" in caplog.text
    finally:
        first.close()


def test_the_live_view_is_off_on_the_rover_and_on_in_sim_unless_the_config_says() -> None:
    assert RoverConfig().live_view.enabled is None
    assert RoverConfig().live_view.host == "127.0.0.1"
    assert RoverConfig().with_live_view_default(True).live_view.enabled is True
    off = RoverConfig.model_validate({"live_view": {"enabled": False}})
    assert off.with_live_view_default(True).live_view.enabled is False
