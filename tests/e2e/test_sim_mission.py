"""A whole simulated VL-Explore mission reaches the teddy bear.

``rover-fw sim`` in-process, exactly as a user runs it: the bundled AWS warehouse map,
the bear at the map's ``target`` place, the rover at its ``start`` (about 6 m away,
the bear off to the left of the start heading), oracle perception, a fixed seed. The
real drivers talk to the simulated ESC node, FC and LiDAR; the firmware's pipeline,
mission, supervisor and recorder run as on the rover. The mission must look around,
lock on, approach and stop near the bear, and leave a readable report and recording.
About 25 s of wall time here (15 s simulated at real time, plus start-up).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from rover_fw.runtime.channels.records import StateTransition
from rover_fw.runtime.recording_reader import Recording

pytestmark = pytest.mark.slow

TARGET = "a brown teddy bear"
MAX_FINAL_DISTANCE_M = 1.5  # bear centre to rover centre; the success rule stops at ~1 m
WALL_TIMEOUT_S = 150


@pytest.fixture(scope="module")
def egl() -> None:
    """Missions need the EGL renderer; TinyRenderer takes seconds per frame on this map."""
    pytest.importorskip("pybullet")
    from sim_hal.world.engine import Engine, RenderBackendError

    try:
        engine = Engine("egl")
    except RenderBackendError as exc:
        pytest.skip(f"PyBullet EGL rendering unavailable: {exc}")
    engine.close()


@pytest.fixture(scope="module")
def mission(bundled_map: Path, egl: None, tmp_path_factory: pytest.TempPathFactory) -> Path:
    from rover_fw.cli import main

    out = tmp_path_factory.mktemp("sim") / "mission"
    argv = ["sim", "--map", str(bundled_map), "--target", TARGET, "--perception", "oracle"]
    argv += ["--seed", "0", "--out", str(out), "--timeout", str(WALL_TIMEOUT_S), "--no-gcs"]
    code = main(argv)
    assert (out / "summary.json").is_file(), "the mission wrote no report"
    summary = json.loads((out / "summary.json").read_text())
    assert code == 0, f"rover-fw sim exited {code}: {summary['outcome']}: {summary['reason']}"
    return out


def summary_of(folder: Path) -> dict:
    return json.loads((folder / "summary.json").read_text())


def test_the_mission_ends_done_near_the_bear(mission: Path) -> None:
    s = summary_of(mission)
    assert s["outcome"] == "done", s["reason"]
    _, x, y, _ = s["trajectory"][-1]  # ground truth in simulation
    tx, ty = s["target_xy"]
    final = math.hypot(tx - x, ty - y)
    assert final < MAX_FINAL_DISTANCE_M, f"stopped {final:.2f} m from the bear"
    start = s["trajectory"][0]
    assert math.hypot(tx - start[1], ty - start[2]) > 4.0  # it did have to drive there
    assert s["contacts"] == 0  # the supervisor kept it off every wall and shelf
    assert s["perception_source"] == "oracle"


def test_decisions_were_measured(mission: Path) -> None:
    s = summary_of(mission)
    p50 = s["decision_delay_p50_s"]
    assert p50 is not None and math.isfinite(p50) and 0.0 < p50 < 2.0
    assert s["decisions_per_s"] > 1.0 and s["frames"] > 20


def test_the_report_folder_holds_the_report_and_its_images(mission: Path) -> None:
    report = (mission / "report.md").read_text()
    assert "| outcome | done" in report and "final distance to target (truth)" in report
    assert "oracle" in report.splitlines()[2]  # says up front that this is not CLIP
    for name in ("trajectory.png", "timeline.png", "look_around_0.png"):
        assert (mission / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name


def test_the_recording_reads_back_and_its_transitions_end_in_done(mission: Path) -> None:
    recordings = list(mission.glob("*.mcap"))
    assert len(recordings) == 1
    rec = Recording(recordings[0], kinds={StateTransition})
    transitions = [r for r in rec if isinstance(r, StateTransition)]
    assert rec.complete and rec.errors == []
    assert transitions[0].source == "idle" and transitions[0].dest == "look_around"
    assert transitions[-1].dest == "done" and transitions[-1].trigger == "succeed"
    path = [t.dest for t in transitions if t.dest != "halted"]  # start-up holds aside
    assert path[path.index("target_lock") - 1] == "look_around"  # spotted while looking
    s = summary_of(mission)
    assert len(transitions) == len(s["transitions"])
