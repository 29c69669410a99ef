"""A whole simulated VL-Explore mission reaches the teddy bear.

``rover-fw sim`` in-process, exactly as a user runs it: the bundled AWS warehouse map,
the bear at the map's ``target`` place, the rover at its ``start`` (about 6 m away,
the bear off to the left of the start heading), oracle perception, a fixed seed. The
real drivers talk to the simulated ESC node, FC and LiDAR; the firmware's pipeline,
mission, supervisor and recorder run as on the rover. The mission must look around,
lock on, approach and stop near the bear, and leave a readable report and recording.
While it runs, a WebSocket client watches the live view (on by default in sim, here on a
free loopback port); afterwards every message of the recording is judged as Foxglove
judges it. About 25 s of wall time here (15 s simulated at real time, plus start-up).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import NamedTuple

import pytest
from support.links import free_tcp_port
from support.live import LiveWatcher
from support.recordings import check_recording

from rover_fw.runtime.channels.records import StateTransition
from rover_fw.runtime.recording_reader import Recording

pytestmark = pytest.mark.slow

TARGET = "a brown teddy bear"
MAX_FINAL_DISTANCE_M = 1.5  # bear centre to rover centre; the success rule stops at ~1 m
WALL_TIMEOUT_S = 150


LIVE_TOPICS = {"/lidar", "/odometry", "/camera", "/tf"}


class SimRun(NamedTuple):
    folder: Path
    live: LiveWatcher


@pytest.fixture(scope="module")
def run(bundled_map: Path, egl: None, tmp_path_factory: pytest.TempPathFactory) -> SimRun:
    from rover_fw.cli import main

    root = tmp_path_factory.mktemp("sim")
    out = root / "mission"
    port = free_tcp_port()
    config = root / "rover.yaml"
    config.write_text(f"live_view: {{host: 127.0.0.1, port: {port}}}\n")  # enabled: sim default
    watcher = LiveWatcher(f"ws://127.0.0.1:{port}", LIVE_TOPICS, timeout=WALL_TIMEOUT_S)
    watcher.start()
    argv = ["sim", "--map", str(bundled_map), "--target", TARGET, "--perception", "oracle"]
    argv += ["--seed", "0", "--out", str(out), "--timeout", str(WALL_TIMEOUT_S), "--no-gcs"]
    code = main([*argv, "--config", str(config)])
    watcher.join(10)
    assert (out / "summary.json").is_file(), "the mission wrote no report"
    summary = json.loads((out / "summary.json").read_text())
    assert code == 0, f"rover-fw sim exited {code}: {summary['outcome']}: {summary['reason']}"
    return SimRun(out, watcher)


@pytest.fixture(scope="module")
def mission(run: SimRun) -> Path:
    return run.folder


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
    assert "| familiarity AUC (truth) |" in report  # the oracle's familiarity vs seen views
    assert "oracle" in report.splitlines()[2]  # says up front that this is not CLIP
    for name in ("trajectory.png", "timeline.png", "look_around_0.png"):
        assert (mission / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name


def test_the_recording_reads_back_and_its_transitions_end_in_done(mission: Path) -> None:
    recordings = list(mission.glob("*.mcap"))
    assert len(recordings) == 1
    s = summary_of(mission)
    assert s["recording"] == recordings[0].name  # the report names its recording
    assert f"| recording | [{recordings[0].name}]" in (mission / "report.md").read_text()
    rec = Recording(recordings[0], kinds={StateTransition})
    transitions = [r for r in rec if isinstance(r, StateTransition)]
    assert rec.complete and rec.errors == []
    assert transitions[0].source == "idle" and transitions[0].dest == "look_around"
    assert transitions[-1].dest == "done" and transitions[-1].trigger == "succeed"
    path = [t.dest for t in transitions if t.dest != "halted"]  # start-up holds aside
    assert path[path.index("target_lock") - 1] == "look_around"  # spotted while looking
    assert len(transitions) == len(s["transitions"])


def test_every_message_of_the_recording_is_one_foxglove_accepts(mission: Path) -> None:
    (recording,) = mission.glob("*.mcap")
    counts = check_recording(recording)
    expected = {"/camera", "/camera/calibration", "/perception", "/state", "/command/motion"}
    expected |= {"/command/wheel", "/odometry", "/tf", "/trajectory", "/lidar", "/map"}
    expected |= {"/scene", "/supervisor/events", "/log"}
    assert set(counts) == expected, expected - set(counts)
    assert counts["/map"] == 1 and counts["/scene"] >= 2  # the bear, then each look-around
    assert counts["/lidar"] > 50 and counts["/camera"] > 20


def test_a_websocket_client_watched_the_mission_live(run: SimRun) -> None:
    watcher = run.live
    assert watcher.error is None, watcher.error
    assert set(watcher.seen) >= LIVE_TOPICS, sorted(watcher.seen)
    for topic in LIVE_TOPICS:
        assert len(watcher.seen[topic]) >= 3, topic
    scan = json.loads(watcher.seen["/lidar"][0][1])
    assert scan["frame_id"] == "lidar" and len(scan["ranges"]) > 100
    pose = json.loads(watcher.seen["/odometry"][-1][1])
    assert pose["frame_id"] == "odom" and "distance" in pose
    image = json.loads(watcher.seen["/camera"][0][1])
    assert image["format"] == "jpeg" and len(image["data"]) > 1000
    log_ns = watcher.seen["/lidar"][0][0]
    assert log_ns > 1_700_000_000 * 10**9  # wall clock, as in the file
