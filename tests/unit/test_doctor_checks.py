"""The doctor's checks one by one on made-up machines (sysfs, ip output, exports, caches)."""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pytest

from rover_fw.cli import main
from rover_fw.config import RoverConfig, load_config_text
from rover_fw.deploy.doctor import Status, can_bus, clock, disk, models, prompt_cache
from rover_fw.deploy.models import text_cache_id
from rover_fw.middleware.prompts import load_database

META = {
    "model": "ViT-B-32",
    "weights_id": "f00d",
    "embed_dim": 512,
    "context_length": 77,
    "input": {"size": [224, 224], "mean": [0, 0, 0], "std": [1, 1, 1]},
}


def _sysfs(tmp_path: Path, flags: str | None) -> Path:
    net = tmp_path / "net"
    net.mkdir()
    if flags is not None:
        (net / "can0").mkdir()
        (net / "can0" / "flags").write_text(flags + "\n")
    return net


def _ip(bitrate: int, state: str):
    info = {
        "linkinfo": {
            "info_kind": "can",
            "info_data": {"state": state, "bittiming": {"bitrate": bitrate}},
        }
    }
    return lambda channel: info


CAN_CASES = {
    "absent": (None, 0, "", Status.FAIL, "no interface can0"),
    "down": ("0x80", 1_000_000, "STOPPED", Status.FAIL, "is down"),
    "wrong bitrate": ("0x40c1", 500_000, "ERROR-ACTIVE", Status.FAIL, "runs at 500000 bit/s"),
    "bus-off": ("0x40c1", 1_000_000, "BUS-OFF", Status.FAIL, "bus-off"),
    "errors": ("0x40c1", 1_000_000, "ERROR-PASSIVE", Status.WARN, "ERROR-PASSIVE"),
    "fine": ("0x40c1", 1_000_000, "ERROR-ACTIVE", Status.OK, "up at 1000000 bit/s"),
}


@pytest.mark.parametrize("case", sorted(CAN_CASES))
def test_can_bus(tmp_path: Path, case: str) -> None:
    flags, bitrate, state, status, words = CAN_CASES[case]
    check = can_bus("can0", 1_000_000, _sysfs(tmp_path, flags), _ip(bitrate, state))
    assert check.status is status and words in check.detail
    assert (check.fix != "") == (status is not Status.OK)


def _export(folder: Path, files: dict[str, bytes]) -> Path:
    folder.mkdir()
    (folder / "rover-clip.json").write_text(json.dumps(META))
    for name, data in files.items():
        (folder / name).write_bytes(data)
    return folder


def _config(weights: Path | None, extra: str = "") -> RoverConfig:
    where = str(weights) if weights else "null"
    pipe = f"pipeline: {{weights: {where}, encoder: onnx, precision: fp32}}\n"
    return load_config_text(pipe + extra)


def test_models_fail_without_an_export_or_with_a_short_one(tmp_path: Path) -> None:
    check, meta = models(_config(None))
    assert check.status is Status.FAIL and "offline" in check.detail and meta is None
    oracle = load_config_text("pipeline: {perception: oracle}\n")
    assert "simulation only" in models(oracle)[0].detail
    short = _export(
        tmp_path / "short", {"tokenizer.json": b"{}", "text.onnx": b"x", "visual.onnx": b""}
    )
    check, _ = models(_config(short))
    assert check.status is Status.FAIL and "visual.onnx" in check.detail


def test_models_ok_and_the_prompt_cache_cold_then_warm(tmp_path: Path) -> None:
    export = _export(
        tmp_path / "onnx", {"tokenizer.json": b"{}", "text.onnx": b"x", "visual.onnx": b"x"}
    )
    cache = tmp_path / "cache"
    config = _config(export, f"prompts: {{cache_dir: '{cache}'}}\n")
    check, meta = models(config)
    assert check.status is Status.OK and meta == META
    cold = prompt_cache(config, meta)
    assert cold.status is Status.WARN and "not cached" in cold.detail
    prompts = load_database(config.prompts.navigability).prompts
    cache.mkdir()
    np.savez(
        cache / "a.npz",
        cache_id=np.array(text_cache_id(META)),
        texts=np.array(prompts, dtype=np.str_),
        vectors=np.zeros((len(prompts), 4), np.float32),
    )
    (cache / "garbled.npz").write_bytes(b"not a zip")
    assert prompt_cache(config, meta).status is Status.OK


def test_disk_and_clock(tmp_path: Path) -> None:
    tight = load_config_text("deploy: {min_free_gb: 1.0e+9}\n")
    assert disk(tight, tmp_path).status is Status.WARN
    assert disk(RoverConfig(), tmp_path).status is Status.OK
    assert clock(RoverConfig(), now=0.0).status is Status.WARN  # 1970: no RTC, no NTP yet
    assert clock(RoverConfig(), now=time.time()).status is Status.OK


def test_doctor_on_this_machine_says_what_is_missing(tmp_path: Path, capsys) -> None:
    config = tmp_path / "rover.yaml"
    config.write_text(f"devices: {{camera: 'opencv:{tmp_path}/none.mp4'}}\n")
    assert main(["doctor", "--config", str(config), "--timeout", "0.5"]) == 1
    out = capsys.readouterr().out
    assert "the rover cannot drive" in out
    for row in ("CAN bus", "flight controller", "camera", "LiDAR", "models", "disk", "clock"):
        assert row in out
    config.write_text("limits: {throttle_cap: 5}\n")
    assert main(["doctor", "--config", str(config)]) == 1
    assert "throttle_cap" in capsys.readouterr().out
