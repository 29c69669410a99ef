"""Replay: the same perception reproduces the recording; new prompts change it, visibly."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

pytest.importorskip("open_clip")

from drivers.clock import SystemClock
from hal.types import Attitude, Frame, Pose
from rover_fw.config import load_config_text
from rover_fw.perception.encoders.random_weights import (
    TINY_MODEL,
)
from rover_fw.runtime.clip_source import PerceptionFrontend
from rover_fw.runtime.recorder import Recorder
from rover_fw.runtime.replay import recorded_config, replay, write_replay_report
from statemachine import Mission

NEW_PROMPTS = """\
name: navigability
positive:
  templates: ["a photo of a (wide|empty) {corridor|floor}"]
negative:
  templates: ["a photo of a (tall|wooden) {shelf|cabinet}"]
"""


def _config(onnx: Path, cache: Path, rec: Path):
    return load_config_text(
        f"pipeline: {{encoder: onnx, model: {TINY_MODEL}, weights: '{onnx}', device: cpu}}\n"
        f"prompts: {{cache_dir: '{cache}', target_text: 'a brown teddy bear'}}\n"
        f"recorder: {{folder: '{rec}'}}\n"
    )


def _jpeg(frame: Frame, config) -> Frame:
    ok, data = cv2.imencode(
        ".jpg", frame.image[:, :, ::-1], [cv2.IMWRITE_JPEG_QUALITY, config.recorder.jpeg_quality]
    )
    assert ok
    rgb = np.ascontiguousarray(cv2.imdecode(data, cv2.IMREAD_COLOR)[:, :, ::-1])
    return Frame(rgb, frame.stamp, frame.color_order, frame.seq)


def _record(config, n: int = 12) -> Path:
    """A mission recorded the way the firmware does it: frame, perception, decision, pose."""
    clock = SystemClock()
    front = PerceptionFrontend.from_config(config, "a brown teddy bear")
    mission = Mission(config)
    rec = Recorder.for_mission(config, clock, name="replay test")
    rng = np.random.default_rng(3)
    for i in range(n):
        t = 100.0 + 0.1 * i
        yaw = 0.3 * i
        pose = Pose(
            x=0.05 * i, yaw=math.atan2(math.sin(yaw), math.cos(yaw)), stamp=t, distance=0.05 * i
        )
        rec.pose(pose)
        ramp = np.linspace(0, 200, 128, dtype=np.float32)[None, :, None]
        image = np.clip(ramp + rng.normal(0, 8, (96, 128, 3)) + 20 * i, 0, 255).astype(np.uint8)
        frame = Frame(image, stamp=t, seq=i)
        rec.frame(frame)
        if i == 0:
            mission.start(now=t)
        # what the replay sees is the JPEG in the file, so decide on the decoded frame
        p = front.correlate(front.infer(front.preprocess(_jpeg(frame, config))))
        rec.perception(p)
        cmd = mission.step(p, pose, Attitude(0, 0, pose.yaw, 0.0, t), halted=False, now=t)
        rec.motion(cmd)
    for r in mission.history:
        rec.transition(r.source, r.dest, r.trigger, r.reason)
    path = rec.path
    rec.close()
    return path


def test_replay_with_the_same_perception_changes_nothing_new_prompts_do(
    tiny_clip_onnx: Path, tmp_path: Path
) -> None:
    config = _config(tiny_clip_onnx, tmp_path / "cache", tmp_path / "rec")
    path = _record(config)
    assert recorded_config(path) == config

    same = replay(path, config, PerceptionFrontend.from_config(config, "a brown teddy bear"))
    assert len(same.frames) == 12 and len(same.compared()) == 12
    assert same.mean_abs_change("navigability") < 1e-5
    assert same.mean_abs_change("target") < 1e-5
    assert same.commands_changed() == 0
    assert [r[2] for r in same.replayed_transitions][:1] == ["look_around"]

    prompts = tmp_path / "nav.yaml"
    prompts.write_text(NEW_PROMPTS)
    new_config = config.model_copy(
        update={"prompts": config.prompts.model_copy(update={"navigability": str(prompts)})}
    )
    changed = replay(path, new_config, PerceptionFrontend.from_config(new_config, "a bear"))
    assert changed.mean_abs_change("navigability") > 0.01
    report = write_replay_report(changed, tmp_path / "out", 0.2)
    text = report.read_text()
    assert "| frames | 12 with scores | 12 |" in text
    assert (tmp_path / "out" / "replay.png").read_bytes()[:4] == b"\x89PNG"


def test_replay_cli(tiny_clip_onnx: Path, tmp_path: Path) -> None:
    config = _config(tiny_clip_onnx, tmp_path / "cache", tmp_path / "rec")
    path = _record(config, n=6)
    prompts = tmp_path / "nav.yaml"
    prompts.write_text(NEW_PROMPTS)
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "rover_fw",
            "replay",
            str(path),
            "--prompts",
            str(prompts),
            "--out",
            str(tmp_path / "r"),
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert out.returncode == 0, out.stderr
    assert "6 frames replayed" in out.stdout
    assert (tmp_path / "r" / "replay.md").exists()


def test_replay_rejects_a_file_that_is_not_a_recording(tmp_path: Path) -> None:
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"not an mcap file at all")
    out = subprocess.run(
        [sys.executable, "-m", "rover_fw", "replay", str(bad)],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert out.returncode == 2
    assert "bad.mcap" in out.stderr
