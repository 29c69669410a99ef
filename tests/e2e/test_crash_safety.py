"""``kill -9`` of ``rover-fw sim`` missions: the recording survives, a restart waits its checks.

Two missions, each killed at a moment drawn at random (seeded, so a failure repeats),
and after each kill the firmware started again, as systemd restarts it. The rules are
``support.crash``'s; ``python -m tests.measure.crash_safety`` runs 20. About 45 s of
wall time for both here.
"""

from __future__ import annotations

import random
from pathlib import Path

import pytest
from support.crash import crash, judge_crash, restart_after

pytestmark = pytest.mark.slow

KILL_WINDOW_S = (1.0, 10.0)  # after the recording appeared; the mission lasts about 15 s


@pytest.mark.parametrize("seed", [1, 2])
def test_a_killed_mission_keeps_its_recording_up_to_the_last_second(
    bundled_map: Path, egl: None, tmp_path: Path, seed: int
) -> None:
    moment = random.Random(seed).uniform(*KILL_WINDOW_S)
    run = crash(tmp_path / "mission", bundled_map, seed, moment)
    assert run.killed_ns is not None, f"the mission ended before the kill at {moment:.1f} s"
    verdict = judge_crash(run)
    assert not verdict.problems, verdict
    assert verdict.records > 0 and verdict.since_write_s is not None
    start = restart_after(tmp_path / "restart", bundled_map, seed)
    assert not start.problems, start
    assert "lidar_health" in start.startup_holds  # it did start blind, and waited
