"""``rover-fw doctor``: can this rover drive, and if not, what to fix.

Every configured device is opened through the same registry the firmware uses and
watched for a bounded time (the four device probes run side by side): the CAN bus
(interface up, bitrate, bus state), the ESCs answering, the flight controller's
heartbeat and attitude, a camera frame, a LiDAR revolution. Then the files: the ONNX
export the config loads, the prompt embeddings cached for it, free disk for the
recordings, and a wall clock that is not before this firmware was installed.

A ``FAIL`` means the rover cannot drive (the firmware would refuse to start, or the
supervisor would hold the wheels); a ``warn`` means it drives, degraded. Opening the
ESC bus transmits only zero throttle. The firmware's service holds the serial ports
and the camera, so run the doctor with the service stopped (``rover-fw install`` does).
"""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from datetime import UTC, datetime
from enum import StrEnum
from pathlib import Path
from typing import Any

import numpy as np
from rich.table import Table

import rover_fw
from hal.interfaces import Device
from hal.registry import build_device
from hal.types import WHEEL_NAMES
from rover_fw.config.schema import RoverConfig
from rover_fw.deploy.layout import CAN_SERVICE, STATE_DIR, serial_port, socketcan_channel
from rover_fw.deploy.models import (
    cached_prompts,
    measured,
    missing_files,
    required_files,
    text_cache_id,
    visual_towers,
)
from rover_fw.middleware.prompts import PromptError, load_database
from rover_fw.perception.encoders.base import EncoderError
from rover_fw.perception.encoders.ort_backend import read_metadata, tower_file

POLL_S = 0.05
IFF_UP = 0x1

Opener = Callable[[str, str], Any]  # (kind, device string) -> an opened device


class Status(StrEnum):
    OK = "ok"
    WARN = "warn"
    FAIL = "FAIL"


@dataclass(frozen=True)
class Check:
    name: str
    status: Status
    detail: str
    fix: str = ""


@dataclass(frozen=True)
class Report:
    checks: tuple[Check, ...]

    @property
    def can_drive(self) -> bool:
        return all(c.status is not Status.FAIL for c in self.checks)

    def table(self) -> Table:
        colour = {Status.OK: "green", Status.WARN: "yellow", Status.FAIL: "bold red"}
        table = Table(title="rover-fw doctor", show_lines=True)
        for column in ("check", "status", "detail", "fix"):
            table.add_column(column, overflow="fold")
        for c in self.checks:
            table.add_row(c.name, f"[{colour[c.status]}]{c.status}[/]", c.detail, c.fix)
        return table

    def verdict(self) -> str:
        failed = [c.name for c in self.checks if c.status is Status.FAIL]
        if not failed:
            return "the rover can drive"
        return f"the rover cannot drive: {', '.join(failed)}"


def _wait(predicate: Callable[[], bool], timeout_s: float) -> bool:
    """Poll ``predicate`` until it holds or ``timeout_s`` (wall time) pass."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() >= deadline:
            return False
        time.sleep(POLL_S)
    return True


def _last_error(device: Device) -> str:
    error = device.health.last_error
    return f"; last error: {error}" if error else ""


def _ip_details(channel: str) -> dict[str, Any] | None:
    """``ip -details -json link show CHANNEL`` (bitrate and bus state), None without ``ip``."""
    try:
        done = subprocess.run(
            ["ip", "-details", "-json", "link", "show", channel],
            capture_output=True,
            text=True,
            check=False,
            timeout=10,
        )
        return json.loads(done.stdout)[0] if done.returncode == 0 else None
    except (OSError, ValueError, IndexError, subprocess.TimeoutExpired):
        return None


def can_bus(
    channel: str,
    bitrate: int,
    net: Path = Path("/sys/class/net"),
    details: Callable[[str], dict[str, Any] | None] = _ip_details,
) -> Check:
    """The kernel CAN interface: present, up, at the configured bitrate, not bus-off."""
    restart = f"sudo systemctl restart {CAN_SERVICE} (sets {channel} up at {bitrate} bit/s)"
    if not (net / channel).exists():
        return Check(
            "CAN bus",
            Status.FAIL,
            f"no interface {channel}",
            "plug the USB-CAN adapter; on a Jetson's own controller: enable its pins "
            "(jetson-io) and `modprobe mttcan`",
        )
    if not int((net / channel / "flags").read_text(), 16) & IFF_UP:
        return Check("CAN bus", Status.FAIL, f"{channel} is down", restart)
    info = ((details(channel) or {}).get("linkinfo") or {}).get("info_data") or {}
    actual = (info.get("bittiming") or {}).get("bitrate")
    state = info.get("state", "state unknown")
    if actual is not None and actual != bitrate:
        return Check(
            "CAN bus",
            Status.FAIL,
            f"{channel} runs at {actual} bit/s, deploy.can_bitrate is {bitrate}",
            restart,
        )
    if state == "BUS-OFF":
        return Check(
            "CAN bus",
            Status.FAIL,
            f"{channel} is bus-off",
            "check CAN-H/CAN-L wiring, 120 ohm termination at both ends, ESC bitrate",
        )
    rate = f" at {actual} bit/s" if actual is not None else ""
    status = Status.WARN if state in ("ERROR-WARNING", "ERROR-PASSIVE") else Status.OK
    fix = "bus errors: check wiring and termination" if status is Status.WARN else ""
    return Check("CAN bus", status, f"{channel} up{rate}, {state}", fix)


class DeviceProbe:
    """Opens each configured device and watches it for at most ``timeout_s``."""

    def __init__(self, config: RoverConfig, open_device: Opener, timeout_s: float) -> None:
        self.config = config
        self.open = open_device
        self.timeout_s = timeout_s

    def _watch(
        self, name: str, kind: str, text: str, fix: str, watch: Callable[[Any], list[Check]]
    ) -> list[Check]:
        """Open the device, let ``watch`` judge it, close it; failing to open is the finding."""
        port = serial_port(kind, text) if kind in ("fc", "lidar") else None
        if port is not None and not Path(port).exists():
            return [Check(name, Status.FAIL, f"{port} does not exist ({text})", fix)]
        try:
            device = self.open(kind, text)
        except Exception as exc:  # every way a device fails to open is a finding here
            return [Check(name, Status.FAIL, f"cannot open: {exc}", fix)]
        try:
            return watch(device)
        finally:
            device.close()

    def esc(self) -> list[Check]:
        config = self.config
        text = config.devices.esc
        channel = socketcan_channel(config.devices)
        bus = can_bus(channel, config.deploy.can_bitrate) if channel is not None else None
        if bus is not None and bus.status is Status.FAIL:
            return [bus, Check("ESCs", Status.FAIL, "not checked: no CAN bus", "the CAN bus first")]
        fix = (
            "check ESC power and CAN wiring; esc.wheel_ids must be the ESCs' indices "
            "(DroneCAN RawCommand slots / VESC CAN ids)"
        )

        opened = False

        def answering(esc: Any) -> list[Check]:
            nonlocal opened
            opened = True
            _wait(lambda: all(t is not None for t in esc.telemetry()), self.timeout_s)
            telemetry = esc.telemetry()
            silent = [WHEEL_NAMES[i] for i, t in enumerate(telemetry) if t is None]
            if silent:
                detail = (
                    f"{len(telemetry) - len(silent)}/{len(telemetry)} answering within "
                    f"{self.timeout_s:g} s; silent: {', '.join(silent)}{_last_error(esc)}"
                )
                return [Check("ESCs", Status.FAIL, detail, fix)]
            volts = min(t.voltage for t in telemetry if t is not None)
            return [Check("ESCs", Status.OK, f"4/4 answering, lowest supply {volts:.1f} V")]

        escs = self._watch("ESCs", "esc", text, fix, answering)
        if bus is None:  # no kernel interface to look at: the bus is up if it opened
            status = Status.OK if opened else Status.FAIL
            said = "opened" if opened else "did not open"
            bus = Check("CAN bus", status, f"{text} {said}", "" if opened else "see the ESCs row")
        return [bus, *escs]

    def fc(self) -> list[Check]:
        text = self.config.devices.fc
        name = "flight controller"

        def streaming(fc: Any) -> list[Check]:
            start = time.monotonic()
            if not _wait(fc.link_ok, self.timeout_s):
                detail = (
                    f"no HEARTBEAT from system {self.config.fc.system_id} in "
                    f"{self.timeout_s:g} s on {text}{_last_error(fc)}"
                )
                fix = (
                    "check the baud rate (ArduPilot SERIALn_BAUD, SERIALn_PROTOCOL 2), fc.system_id"
                )
                return [Check(name, Status.FAIL, detail, fix)]
            left = max(0.0, self.timeout_s - (time.monotonic() - start))
            if not _wait(lambda: fc.attitude() is not None, left):
                detail = "heartbeat, but no ATTITUDE (the supervisor holds without it)"
                fix = "the autopilot ignored SET_MESSAGE_INTERVAL: stream ATTITUDE (SRn_EXTRA1)"
                return [Check(name, Status.FAIL, detail, fix)]
            yaw = math.degrees(fc.attitude().yaw)
            return [Check(name, Status.OK, f"heartbeat, attitude (yaw {yaw:.0f} deg)")]

        fix = (
            "plug the flight controller; its USB id must match deploy.fc_usb "
            "(udevadm info -q property -n /dev/ttyACM0 | grep -E 'ID_(VENDOR|MODEL)_ID')"
        )
        return self._watch(name, "fc", text, fix, streaming)

    def camera(self) -> list[Check]:
        text = self.config.devices.camera
        fix = "check the cable and the device string (v4l2-ctl --list-devices)"

        def framing(camera: Any) -> list[Check]:
            frame = None
            deadline = time.monotonic() + self.timeout_s
            while frame is None and time.monotonic() < deadline:
                frame = camera.read(timeout=min(0.5, max(0.0, deadline - time.monotonic())))
            if frame is None:
                detail = f"no frame in {self.timeout_s:g} s from {text}{_last_error(camera)}"
                return [Check("camera", Status.FAIL, detail, fix)]
            h, w = frame.image.shape[:2]
            return [Check("camera", Status.OK, f"{w}x{h} frame from {text}")]

        return self._watch("camera", "camera", text, fix, framing)

    def lidar(self) -> list[Check]:
        text = self.config.devices.lidar
        if text is None:
            return [
                Check("LiDAR", Status.WARN, "none configured: no kill-switch (require_lidar off)")
            ]
        fix = (
            "check that the motor spins, the baud rate (LD06 230400, RPLIDAR A1 115200) and "
            "that its USB id matches deploy.lidar_usb"
        )

        def scanning(lidar: Any) -> list[Check]:
            if not _wait(lambda: lidar.scan() is not None, self.timeout_s):
                detail = (
                    f"no complete revolution in {self.timeout_s:g} s from {text}; "
                    f"counters {lidar.health.snapshot()}{_last_error(lidar)}"
                )
                return [Check("LiDAR", Status.FAIL, detail, fix)]
            ranges = lidar.scan().ranges
            valid = int(np.isfinite(ranges).sum())
            return [
                Check("LiDAR", Status.OK, f"revolution of {ranges.size} points, {valid} returns")
            ]

        return self._watch("LiDAR", "lidar", text, fix, scanning)

    def all(self) -> list[Check]:
        probes = (self.esc, self.fc, self.camera, self.lidar)
        with ThreadPoolExecutor(max_workers=len(probes), thread_name_prefix="doctor") as pool:
            results = [pool.submit(p) for p in probes]
            return [row for r in results for row in r.result()]


def models(config: RoverConfig) -> tuple[Check, dict[str, Any] | None]:
    """The ONNX export the config loads (and its metadata, for the prompt cache)."""
    pipe = config.pipeline
    bundle_fix = "export it (rover-fw model export) and bundle it (make bundle MODELS=DIR)"
    if pipe.perception == "oracle":
        return Check(
            "models",
            Status.FAIL,
            "pipeline.perception is oracle (simulation only)",
            "set pipeline.perception: clip",
        ), None
    if pipe.encoder == "torch":
        return Check(
            "models",
            Status.FAIL,
            "pipeline.encoder torch: the bundle carries no torch",
            f"run the ONNX export (pipeline.encoder onnx or auto); {bundle_fix}",
        ), None
    if pipe.weights is None:
        return Check(
            "models",
            Status.FAIL,
            "pipeline.weights is unset: an offline rover cannot fetch pretrained weights",
            bundle_fix,
        ), None
    folder = Path(pipe.weights).expanduser()
    try:
        meta = read_metadata(folder, pipe.model)
    except EncoderError as exc:
        return Check("models", Status.FAIL, str(exc), bundle_fix), None
    missing = missing_files(pipe, folder)
    if missing:
        return Check(
            "models", Status.FAIL, f"{folder}: missing or empty {', '.join(missing)}", bundle_fix
        ), None
    towers = visual_towers(folder) if measured(pipe) else [tower_file("visual", pipe.precision)]
    size = sum((folder / f).stat().st_size for f in {*required_files(pipe), *towers}) / 1e6
    detail = f"{meta['model']} ({', '.join(towers)}), {size:.0f} MB in {folder}"
    return Check("models", Status.OK, detail), meta


def prompt_cache(config: RoverConfig, meta: dict[str, Any] | None) -> Check:
    """The navigability prompts cached for the export (a cold cache costs start-up time)."""
    if meta is None:
        return Check("prompt cache", Status.WARN, "not checked: no usable model")
    try:
        prompts = load_database(config.prompts.navigability).prompts
    except PromptError as exc:
        return Check("prompt cache", Status.FAIL, str(exc), "fix prompts.navigability")
    key = text_cache_id(meta)
    folder = Path(config.prompts.cache_dir).expanduser()
    cached: set[str] = set()
    for cache_id, texts in cached_prompts(folder).values():
        if cache_id == key:
            cached |= texts
    missing = [p for p in prompts if p not in cached]
    if missing:
        return Check(
            "prompt cache",
            Status.WARN,
            f"{len(missing)} of {len(prompts)} navigability prompts not cached in {folder}",
            "the first start encodes them (seconds on a CPU) and caches them; or bundle a "
            "cache made on the laptop with this export",
        )
    return Check("prompt cache", Status.OK, f"{len(prompts)} navigability prompts cached")


def disk(config: RoverConfig, folder: Path) -> Check:
    """Free space where the mission folders go, against the floor and the rotation budget."""
    free = shutil.disk_usage(folder).free / 1e9
    deploy = config.deploy
    if free < deploy.min_free_gb:
        return Check(
            "disk",
            Status.WARN,
            f"{free:.1f} GB free at {folder} (deploy.min_free_gb {deploy.min_free_gb:g})",
            "rover-fw recordings prune --budget-gb N, or lower deploy.recordings_budget_gb",
        )
    return Check(
        "disk",
        Status.OK,
        f"{free:.1f} GB free at {folder}; recordings kept to {deploy.recordings_budget_gb:g} GB",
    )


def clock(config: RoverConfig, now: float | None = None) -> Check:
    """A wall clock before this firmware was installed is wrong (boards without an RTC
    boot in the past); missions run on the monotonic clock, recordings are stamped wrong."""
    if config.devices.clock == "sim":
        return Check("clock", Status.OK, "simulated clock")
    now = time.time() if now is None else now
    floor = Path(rover_fw.__file__).stat().st_mtime
    shown = datetime.fromtimestamp(now, UTC).strftime("%Y-%m-%d %H:%M UTC")
    if now < floor:
        return Check(
            "clock",
            Status.WARN,
            f"{shown} is before this firmware was installed",
            "set the date (date -s), fit an RTC, or let NTP sync once a network is up",
        )
    return Check("clock", Status.OK, shown)


def run_doctor(
    config: RoverConfig,
    *,
    timeout_s: float = 5.0,
    context: dict[str, Any] | None = None,
    open_device: Opener | None = None,
    folder: Path | None = None,
) -> Report:
    """Every check on ``config``; ``context`` reaches the backends as in ``DeviceSet``
    (the sim rig's clock and world), ``open_device`` replaces the registry (tests)."""
    ctx = dict(context or {})
    device_clock = ctx.pop("clock", None) or build_device("clock", config.devices.clock, **ctx)

    def registry(kind: str, text: str) -> Any:
        return build_device(kind, text, config=config, clock=device_clock, **ctx)

    rows = DeviceProbe(config, open_device or registry, timeout_s).all()
    model_row, meta = models(config)
    where = folder or (STATE_DIR if STATE_DIR.is_dir() else Path.cwd())
    rows += [model_row, prompt_cache(config, meta), disk(config, where), clock(config)]
    return Report(tuple(rows))
