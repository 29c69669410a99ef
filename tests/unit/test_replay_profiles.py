"""Replay reads both recording profiles the same way, and names a damaged file."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from support import ManualClock, ScriptedPerception, perception

from hal.types import Attitude, Frame, Pose
from rover_fw.config.schema import RoverConfig
from rover_fw.runtime.recorder import Recorder
from rover_fw.runtime.replay import recorded_config, replay
from statemachine import Mission


def _scores(frame: Frame):  # the same perception when recording and when replaying
    return perception(frame.stamp, nav=0.2 + 0.05 * (frame.seq % 4), target=-0.6, seq=frame.seq)


def _record(path: Path, config: RoverConfig, n: int = 10) -> Path:
    source = ScriptedPerception(_scores)
    mission = Mission(config)
    rec = Recorder(path, config.recorder, ManualClock(20.0, 0.001), config=config)
    rng = np.random.default_rng(0)
    for i in range(n):
        t = 20.0 + 0.1 * i
        pose = Pose(x=0.05 * i, yaw=0.2 * i, stamp=t, distance=0.05 * i)
        rec.pose(pose)
        frame = Frame(rng.integers(0, 255, (48, 64, 3), dtype=np.uint8), t, seq=i)
        rec.frame(frame)
        if i == 0:
            mission.start(now=t)
        scores = source.correlate(frame)
        rec.perception(scores)
        rec.motion(
            mission.step(scores, pose, Attitude(0, 0, pose.yaw, 0.0, t), halted=False, now=t)
        )
    rec.close()
    return path


@pytest.mark.parametrize("profile", ["foxglove", "ros2"])
def test_a_replay_with_the_same_perception_changes_nothing(tmp_path: Path, profile: str) -> None:
    config = RoverConfig.model_validate(
        {"recorder": {"profile": profile, "fsync": False, "max_pending_frames": 100}}
    )
    path = _record(tmp_path / "m.mcap", config)
    assert recorded_config(path) == config
    result = replay(path, config, ScriptedPerception(_scores))
    assert result.errors == []
    assert len(result.frames) == len(result.compared()) == 10
    assert sum(f.original_command is not None for f in result.frames) == 10
    assert result.commands_changed() == 0
    assert result.mean_abs_change("navigability") == 0.0
    assert not math.isnan(result.mean_abs_change("target"))


def test_a_damaged_recording_is_named_and_counted_not_raised(tmp_path: Path) -> None:
    config = RoverConfig.model_validate({"recorder": {"fsync": False, "max_pending_frames": 100}})
    data = _record(tmp_path / "m.mcap", config).read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 3])
    result = replay(cut, config, ScriptedPerception(_scores))
    assert 0 < len(result.frames) < 10
    assert result.errors and "cut.mcap: at byte" in result.errors[0]
