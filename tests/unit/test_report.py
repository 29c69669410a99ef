"""Mission report: images and Markdown written from a summary."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from rover_fw.runtime.report import MapLayer, MissionSummary, path_length, write_report


def _summary(source: str = "oracle") -> MissionSummary:
    traj = [(t * 0.5, math.cos(t / 5), math.sin(t / 5), t / 5) for t in range(40)]
    return MissionSummary(
        target="a brown teddy bear",
        perception_source=source,
        outcome="done",
        reason="target confirmed",
        duration_s=20.0,
        path_length_m=path_length([(x, y) for _, x, y, _ in traj]),
        decision_delay_p50_s=0.08,
        decision_delay_p95_s=0.12,
        decisions_per_s=9.5,
        frames=190,
        trajectory=traj,
        transitions=[
            (0.0, "idle", "look_around", "start"),
            (6.0, "look_around", "navigate", "C0"),
            (15.0, "navigate", "target_lock", "seen"),
            (20.0, "target_lock", "done", "ok"),
        ],
        supervisor_events=[(9.0, "lidar", "obstacle 0.30 m ahead")],
        target_xy=(0.5, 0.8),
    )


def test_path_length() -> None:
    assert path_length([(0, 0), (3, 4), (3, 5)]) == pytest.approx(6.0)
    assert path_length([(1, 1)]) == 0.0


def test_report_writes_images_markdown_and_json(tmp_path: Path) -> None:
    grid = np.zeros((50, 60), bool)
    grid[0, :] = grid[-1, :] = True
    report = write_report(_summary(), tmp_path, MapLayer(grid, 0.05, (-1.5, -1.2)))
    text = report.read_text()
    assert "| outcome | done (target confirmed) |" in text
    assert "| decision delay p50 | 80.0 ms |" in text
    assert "**oracle**" in text
    assert "| 9.00 | lidar | obstacle 0.30 m ahead |" in text
    for name in ("trajectory.png", "timeline.png"):
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    data = json.loads((tmp_path / "summary.json").read_text())
    assert data["outcome"] == "done" and len(data["trajectory"]) == 40


def test_clip_report_has_no_oracle_label(tmp_path: Path) -> None:
    s = _summary("clip")
    s.decision_delay_p95_s = float("nan")
    text = write_report(s, tmp_path).read_text()
    assert "oracle" not in text
    assert "| decision delay p95 | n/a |" in text
