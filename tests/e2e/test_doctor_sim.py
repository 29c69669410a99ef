"""``rover-fw doctor`` against the simulated rover: the real drivers on the sim's wires.

The rig's ESC node (virtual CAN), MAVLink vehicle (loopback UDP), LD06 (pty) and camera
answer the doctor's probes; switching one off (ESC telemetry, FC silence, LiDAR hold,
a frozen camera) must turn exactly its row red. CLIP is a tiny random-weight ONNX
export, and the prompt cache is filled by the real encoder, so the models and cache
rows check what a rover loads.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from hal.registry import build_device
from rover_fw.config import RoverConfig, load_config_text
from rover_fw.deploy.doctor import Status, run_doctor

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def rig_config(
    bundled_map: Path, tiny_clip_onnx: Path, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[tuple[Any, RoverConfig]]:
    from rover_fw.perception.encoders.random_weights import TINY_MODEL
    from rover_fw.runtime.launch import build_clip
    from sim_hal.rig import SimRig

    cache = tmp_path_factory.mktemp("cache")
    config = load_config_text(
        f"pipeline: {{encoder: onnx, precision: fp32, model: {TINY_MODEL},"
        f" weights: '{tiny_clip_onnx}', device: cpu}}\n"
        f"prompts: {{cache_dir: '{cache}'}}\ngcs: {{endpoint: null}}\n"
    )
    build_clip(config, "a brown teddy bear")  # the encoder fills the cache, as on a first start
    rig = SimRig(config, bundled_map, target_at=None)
    try:
        rig.start()
        yield rig, config.with_devices(rig.device_strings())
    finally:
        rig.close()


def _doctor(rig: Any, config: RoverConfig, tmp_path: Path, **kwargs: Any):
    return run_doctor(
        config, timeout_s=2.0, context=rig.device_context(), folder=tmp_path, **kwargs
    )


def test_the_simulated_rover_is_all_green(rig_config, tmp_path: Path) -> None:
    rig, config = rig_config
    report = _doctor(rig, config, tmp_path)
    rows = {c.name: c for c in report.checks}
    assert [c.name for c in report.checks] == [
        "CAN bus", "ESCs", "flight controller", "camera", "LiDAR",
        "models", "prompt cache", "disk", "clock",
    ]  # fmt: skip
    assert {c.name: c.status for c in report.checks} == dict.fromkeys(rows, Status.OK), rows
    assert report.can_drive and report.verdict() == "the rover can drive"
    assert rows["ESCs"].detail.startswith("4/4 answering")
    assert rows["camera"].detail.startswith("640x480 frame")


def _frozen_camera(rig: Any, config: RoverConfig) -> Callable[[str, str], Any]:
    context = {k: v for k, v in rig.device_context().items() if k != "clock"}

    def open_device(kind: str, text: str) -> Any:
        device = build_device(kind, text, config=config, clock=rig.clock, **context)
        if kind == "camera":
            device.freeze("stop")  # the sensor delivers nothing behind a live driver
        return device

    return open_device


SWITCHES: dict[str, Callable[[Any, bool], None]] = {
    "ESCs": lambda rig, off: rig.esc.set_telemetry(not off),
    "flight controller": lambda rig, off: rig.fc.silence(off),
    "LiDAR": lambda rig, off: rig.lidar.hold(off),
}


@pytest.mark.parametrize("device", [*SWITCHES, "camera"])
def test_each_device_switched_off_is_reported_missing(
    rig_config, tmp_path: Path, device: str
) -> None:
    rig, config = rig_config
    extra: dict[str, Any] = {}
    if device == "camera":
        extra["open_device"] = _frozen_camera(rig, config)
    else:
        SWITCHES[device](rig, True)
    try:
        report = _doctor(rig, config, tmp_path, **extra)
    finally:
        if device in SWITCHES:
            SWITCHES[device](rig, False)
    failed = {c.name: c for c in report.checks if c.status is not Status.OK}
    assert list(failed) == [device], failed
    assert failed[device].status is Status.FAIL and failed[device].fix
    assert not report.can_drive and device in report.verdict()
