"""The mission recorder: round trip in both profiles, crash survival, damage, never blocking."""

from __future__ import annotations

import json
import logging
import math
import os
import select
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from support import ManualClock, wait_until

from hal.perception import Perception
from hal.types import ColorOrder, Frame, LaserScan, MotionCommand, Pose, WheelCommand
from rover_fw.config.schema import Recorder as RecorderSettings
from rover_fw.config.schema import RoverConfig
from rover_fw.runtime.channels import (
    RUN_METADATA,
    GridMap,
    LogEntry,
    RunMetadata,
    StateTransition,
    profile,
)
from rover_fw.runtime.failsafes import ResumeRule
from rover_fw.runtime.recorder import LogForwarder, Recorder, clear_recordings, mission_recorder
from rover_fw.runtime.recording_reader import Recording, RecordingError, read_recording
from rover_fw.runtime.report import MapLayer
from rover_fw.runtime.trips import EventKind, SupervisorEvent

REPO = Path(__file__).resolve().parents[2]
FAST = RecorderSettings(flush_interval_s=0.05, fsync=False, chunk_size_bytes=2048)
PROFILES = ("foxglove", "ros2")


def step_clock() -> ManualClock:
    """Log times that rise by 1 ms on every read, as the recorder's stamps must."""
    return ManualClock(50.0, step=0.001)


def _image(seed: int = 0) -> np.ndarray:
    """A smooth test picture (JPEG keeps it close), 64 x 96."""
    y, x = np.mgrid[0:64, 0:96]
    rgb = np.stack([x * 2 + seed, y * 3, (x + y) % 255], axis=-1)
    return np.clip(rgb, 0, 255).astype(np.uint8)


def _one_of_each() -> list[object]:
    grid = np.array([[0.1, -0.2, np.nan], [0.5, 0.0, 1.0]])
    angles = np.linspace(-math.pi, math.pi, 90, endpoint=False)
    ranges = np.linspace(0.2, 5.0, 90)
    ranges[3] = np.nan
    return [
        Frame(_image(), 10.0, ColorOrder.RGB, seq=7),
        Perception(grid, grid * 0.5, np.abs(grid), grid + 20, 10.0, seq=7, source="oracle"),
        StateTransition(10.1, "explore", "halted", "halt", "lidar_proximity"),
        MotionCommand(0.3, -0.1, 0.2, stamp=10.2, source_stamp=10.0),
        WheelCommand((0.1, -0.1, 0.05, -0.05), stamp=10.21, source_stamp=10.0),
        Pose(1.0, 2.0, 0.5, 0.3, 0.0, 0.1, 4.2, 10.22, tuple(0.1 * i for i in range(9))),
        LaserScan(angles, ranges, 10.23, intensities=np.full(90, 40.0)),
        LaserScan(np.array([0.0, 0.1, 0.35]), np.array([1.0, 2.0, 3.0]), 10.24),  # uneven
        SupervisorEvent(
            10.3, "lidar_proximity", EventKind.TRIP, "obstacle", ResumeRule.AUTO, {"along_m": 0.3}
        ),
        LogEntry(10.4, 30, "rover_fw.runtime.supervisor", "hold: lidar_proximity", "s.py", 12),
    ]


def _assert_same(a: object, b: object, *, exact_angles: bool = True) -> None:
    """Equal as recorded: JPEG pixels close, float32 (ros2 scans) to 1e-6 relative."""
    assert type(a) is type(b)
    if isinstance(a, Frame):
        assert isinstance(b, Frame)
        assert (a.stamp, a.seq, a.color_order, a.image.shape) == (
            b.stamp,
            b.seq,
            b.color_order,
            b.image.shape,
        )
        assert np.mean(np.abs(a.image.astype(int) - b.image.astype(int))) < 4.0  # JPEG
    elif isinstance(a, LaserScan) and not exact_angles:  # ros2: beams evenly spaced
        np.testing.assert_allclose(a.ranges, b.ranges, rtol=1e-6, equal_nan=True)  # type: ignore[attr-defined]
        assert (a.angles[0], a.angles[-1], a.stamp) == pytest.approx(  # type: ignore[attr-defined]
            (b.angles[0], b.angles[-1], b.stamp)  # type: ignore[attr-defined]
        )
    elif isinstance(a, Perception | LaserScan):
        for name in a.__dataclass_fields__:
            x, y = getattr(a, name), getattr(b, name)
            if isinstance(x, np.ndarray):
                np.testing.assert_allclose(x, y, rtol=1e-6, equal_nan=True)
            else:
                assert x == y, name
    else:
        assert a == b


def _write(path: Path, items: list[object], settings: RecorderSettings = FAST) -> Recorder:
    rec = Recorder(
        path, settings, step_clock(), config=RoverConfig(), metadata={"perception": "oracle"}
    )
    for item in items:
        assert rec.record(item)
    rec.close()
    return rec


@pytest.mark.parametrize("name", PROFILES)
def test_every_type_round_trips(tmp_path: Path, name: str) -> None:
    items = _one_of_each()
    rec = _write(tmp_path / "m.mcap", items, FAST.model_copy(update={"profile": name}))
    assert rec.stats().dropped == {} and rec.health.snapshot() == {}
    recording = Recording(rec.path)
    back = [r for r in recording if not isinstance(r, RunMetadata)]
    assert recording.errors == [] and recording.complete
    assert len(back) == len(items)
    for a, b in zip(items, back, strict=True):
        _assert_same(a, b, exact_angles=name == "foxglove")


def test_log_times_are_wall_clock_and_the_rover_clock_stays_in_the_stamps(tmp_path: Path) -> None:
    before = time.time_ns()
    rec = _write(tmp_path / "m.mcap", [MotionCommand(stamp=50.5)])
    after = time.time_ns()
    with open(rec.path, "rb") as f:
        (_, _, message), *_ = make_reader(f).iter_messages(topics=["/command/motion"])
    assert before <= message.log_time <= after + 10**9  # 1970 would be 0
    body = json.loads(message.data)
    assert body["stamp"] == 50.5  # simulated time in sim, the rover clock on the rover
    assert body["timestamp"]["sec"] == message.publish_time // 10**9 > 1_700_000_000


def test_run_metadata_holds_config_and_version(tmp_path: Path) -> None:
    rec = _write(tmp_path / "m.mcap", [MotionCommand(stamp=1.0)])
    metas = list(read_recording(rec.path, kinds={RunMetadata}))
    run = next(m for m in metas if m.name == RUN_METADATA)
    assert RoverConfig.model_validate(run.config_dict()) == RoverConfig()
    assert run.values["version"]
    stats = next(m for m in metas if m.name == "rover_fw.recorder")
    assert json.loads(stats.values["written"])["/command/motion"] == 1


@pytest.mark.parametrize("name", PROFILES)
def test_the_mcap_library_reads_every_channel(tmp_path: Path, name: str) -> None:
    items = [*_one_of_each(), GridMap(10.5, MapLayer(np.eye(3, dtype=bool), 0.05, (0.0, 0.0)))]
    rec = _write(tmp_path / "m.mcap", items, FAST.model_copy(update={"profile": name}))
    prof = profile(name)
    with open(rec.path, "rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == prof.mcap_profile
        summary = reader.get_summary()
        assert summary is not None
        assert {s.encoding for s in summary.schemas.values()} == {prof.schema_encoding}
        assert {c.message_encoding for c in summary.channels.values()} == {prof.message_encoding}
        seen = {channel.topic for _, channel, _ in reader.iter_messages()}
    assert seen == set(prof.topics) - {"/scene"}  # no target on this map, no look-around


def test_lidar_no_return_is_zero_and_even_spacing_is_foxglove_style(tmp_path: Path) -> None:
    rec = _write(tmp_path / "m.mcap", _one_of_each())
    with open(rec.path, "rb") as f:
        scans = [json.loads(m.data) for _, _, m in make_reader(f).iter_messages(topics="/lidar")]
    assert scans[0]["ranges"][3] == 0.0  # no null: Foxglove's LaserScan holds numbers
    assert scans[0]["frame_id"] == "lidar"  # the mount yaw is in the TF tree
    assert "angles" not in scans[0]  # evenly spaced: start/end angle say it all
    assert scans[1]["angles"] == [0.0, 0.1, 0.35]


def test_several_threads_record_at_once_without_losing_order(tmp_path: Path) -> None:
    rec = Recorder(tmp_path / "m.mcap", FAST, step_clock())

    def worker(k: int) -> None:
        for i in range(150):
            assert rec.motion(MotionCommand(vx=k, stamp=1000.0 * k + i))

    threads = [threading.Thread(target=worker, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    rec.close()
    back = list(read_recording(rec.path, kinds={MotionCommand}))
    assert len(back) == 600
    for k in range(4):
        stamps = [m.stamp for m in back if m.vx == k]
        assert stamps == [1000.0 * k + i for i in range(150)]


def test_recording_never_blocks_drops_are_counted(tmp_path: Path) -> None:
    settings = RecorderSettings(queue_size=8, max_pending_frames=2, fsync=False)
    rec = Recorder(tmp_path / "m.mcap", settings, step_clock())
    gate = threading.Event()
    assert rec._file is not None
    real = rec._file.write

    def stalled(*args: object, **kwargs: object) -> None:
        gate.wait(30)
        real(*args, **kwargs)  # type: ignore[arg-type]

    rec._file.write = stalled  # type: ignore[method-assign]
    frames = [rec.frame(Frame(_image(i), float(i))) for i in range(5)]
    commands = [rec.motion(MotionCommand(stamp=float(i))) for i in range(20)]
    assert sum(frames) <= 3  # one may already sit in the stalled writer
    assert not all(commands)
    dropped = rec.stats().dropped
    assert dropped["/camera"] >= 2 and dropped["/command/motion"] >= 1
    gate.set()
    rec.close()
    accepted = sum(frames) + sum(commands)
    assert len(list(read_recording(rec.path, kinds={Frame, MotionCommand}))) == accepted
    assert rec.stats().written["/camera/calibration"] == sum(frames)  # one per frame written


def test_bad_input_is_counted_not_raised(tmp_path: Path) -> None:
    rec = Recorder(tmp_path / "m.mcap", FAST, step_clock())
    assert rec.record("a string") is False
    bad_scan = LaserScan(np.array([np.nan, 0.1]), np.array([1.0, 1.0]), 1.0)
    assert rec.scan(bad_scan)  # accepted on the caller's side, rejected by the writer
    assert rec.motion(MotionCommand(stamp=-5.0))  # before the clock's start: still wall time
    assert rec.motion(MotionCommand(vx=math.nan, stamp=2.0))  # JSON has no place for nan
    rec.close()
    counts = rec.health.snapshot()
    assert counts["unknown_type"] == 1
    assert counts["encode_error:/lidar"] == 1
    assert counts["encode_error:/command/motion"] == 1
    assert rec.stats().dropped == {"/lidar": 1, "/command/motion": 1}
    back = list(read_recording(rec.path, kinds={MotionCommand}))
    assert [m.stamp for m in back] == [-5.0]
    rec.close()  # idempotent
    assert rec.motion(MotionCommand()) is False


def test_for_mission_names_a_new_file_per_mission(tmp_path: Path) -> None:
    config = RoverConfig()
    a = Recorder.for_mission(config, step_clock(), name="a brown teddy bear!", folder=tmp_path)
    b = Recorder.for_mission(config, step_clock(), name="a brown teddy bear!", folder=tmp_path)
    a.close()
    b.close()
    assert a.path != b.path
    assert a.path.name.endswith("_a-brown-teddy-bear.mcap")
    assert a.path.parent == tmp_path


def test_a_report_folder_keeps_one_recording_the_newest_missions(tmp_path: Path) -> None:
    config = RoverConfig.model_validate({"recorder": {"fsync": False}})
    (tmp_path / "notes.mcap").write_bytes(b"not ours")  # not a recorder's name: kept
    paths = []
    for _ in range(2):
        rec = mission_recorder(
            config, step_clock(), target="a bear", folder=tmp_path, metadata={}, layer=None
        )
        assert rec is not None and rec.path is not None and rec.live is None  # off on the rover
        rec.close()
        paths.append(rec.path)
    left = sorted(p.name for p in tmp_path.glob("*.mcap"))
    assert left == sorted([paths[1].name, "notes.mcap"])
    assert clear_recordings(tmp_path) == [paths[1]]
    off = config.model_copy(
        update={"recorder": config.recorder.model_copy(update={"enabled": False})}
    )
    assert mission_recorder(off, step_clock(), target="x", folder=tmp_path, metadata={}) is None


def test_firmware_log_records_go_to_the_log_channel(tmp_path: Path) -> None:
    rec = Recorder(tmp_path / "m.mcap", FAST, step_clock())
    logger = logging.getLogger("rover_fw.test_recorder")
    handler = LogForwarder(rec, step_clock(), "INFO")
    logger.addHandler(handler)
    try:
        logger.debug("not this one")
        logger.warning("lidar %s", "blind")
    finally:
        logger.removeHandler(handler)
    rec.close()
    (entry,) = read_recording(rec.path, kinds={LogEntry})
    assert (entry.level, entry.name, entry.message) == (30, "rover_fw.test_recorder", "lidar blind")
    assert entry.file.endswith("test_recorder.py") and entry.line > 0


# -- damage ---------------------------------------------------------------------------
def _chunk_offsets(path: Path) -> list[int]:
    offsets = []
    with open(path, "rb") as f:
        records = StreamReader(f, emit_chunks=True).records
        while True:
            at = f.tell()
            try:
                record = next(records)
            except StopIteration:
                return offsets
            if type(record).__name__ == "Chunk":
                offsets.append(at)


def _many(path: Path, n: int = 60) -> list[object]:
    """Write ``n`` motion commands in small chunks; returns what was written."""
    items: list[object] = [MotionCommand(vx=0.01 * i, stamp=float(i + 1)) for i in range(n)]
    _write(path, items, RecorderSettings(chunk_size_bytes=1024, fsync=False))
    return items


def test_a_truncated_file_yields_every_record_before_the_cut(tmp_path: Path) -> None:
    full = tmp_path / "full.mcap"
    items = _many(full)
    data = full.read_bytes()
    cut_path = tmp_path / "cut.mcap"
    for cut in range(0, len(data), max(len(data) // 97, 1)):
        cut_path.write_bytes(data[:cut])
        recording = Recording(cut_path, kinds={MotionCommand})
        back = list(recording)
        assert back == items[: len(back)], cut
        assert recording.errors, cut
        err = recording.errors[0]
        assert err.path == cut_path and 0 <= err.offset <= cut
        assert str(cut_path) in str(err) and f"at byte {err.offset}" in str(err)
    with pytest.raises(RecordingError, match="truncated|not an MCAP|corrupt"):
        list(read_recording(cut_path))


def test_a_corrupt_chunk_is_skipped_and_reading_goes_on(tmp_path: Path) -> None:
    path = tmp_path / "m.mcap"
    items = _many(path)
    offsets = _chunk_offsets(path)
    assert len(offsets) >= 3
    data = bytearray(path.read_bytes())
    data[offsets[1] + 100] ^= 0xFF
    path.write_bytes(bytes(data))
    recording = Recording(path, kinds={MotionCommand})
    back = list(recording)
    assert 0 < len(back) < len(items)
    assert back[0] == items[0] and back[-1] == items[-1]  # before and after the bad chunk
    assert recording.errors[0].offset == offsets[1]
    assert "chunk skipped" in str(recording.errors[0])
    # the closed file's data CRC names the damage too, at its DataEnd
    assert recording.health.snapshot() == {"corrupt_chunk": 1, "data_crc": 1}
    assert recording.errors[1].offset > offsets[-1]


def test_not_an_mcap_file_and_an_empty_file_are_named(tmp_path: Path) -> None:
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"this is not a recording at all")
    with pytest.raises(RecordingError, match=r"junk\.mcap: at byte 0: not an MCAP file"):
        list(read_recording(junk))
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    with pytest.raises(RecordingError, match="empty"):
        list(read_recording(empty))
    with pytest.raises(RecordingError, match="cannot open"):
        list(read_recording(tmp_path / "absent.mcap"))


def test_an_undecodable_message_is_skipped_and_named(tmp_path: Path) -> None:
    rec = Recorder(tmp_path / "m.mcap", FAST, step_clock())
    assert rec._file is not None
    rec._file._writer.add_message(rec._file._channels["/command/motion"], 1, b'{"vx": "fast"}', 1)
    rec.motion(MotionCommand(stamp=3.0))
    rec.close()
    recording = Recording(rec.path, kinds={MotionCommand})
    assert list(recording) == [MotionCommand(stamp=3.0)]
    assert "/command/motion message" in str(recording.errors[0])


# -- crash survival -------------------------------------------------------------------
CHILD = """
import sys, time
from drivers.clock import SystemClock
from hal.types import MotionCommand
from rover_fw.config.schema import Recorder as Settings
from rover_fw.runtime.recorder import Recorder

rec = Recorder(sys.argv[1], Settings(flush_interval_s=0.05, chunk_size_bytes=4096), SystemClock())
last, i = -1, 0
while i < 200000:
    rec.motion(MotionCommand(vx=0.5, stamp=float(i + 1)))
    i += 1
    n = rec.stats().flushed_messages
    if n != last:
        print(n, flush=True)
        last = n
    time.sleep(0.0005)
"""


def test_a_recording_killed_mid_mission_keeps_everything_flushed(tmp_path: Path) -> None:
    path = tmp_path / "killed.mcap"
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    child = subprocess.Popen(
        [sys.executable, "-c", CHILD, str(path)], stdout=subprocess.PIPE, text=True, env=env
    )
    assert child.stdout is not None
    flushed: list[int] = []

    def four_flushes() -> bool:
        ready, _, _ = select.select([child.stdout], [], [], 0.1)
        if ready:
            line = child.stdout.readline()  # type: ignore[union-attr]
            assert line, f"the child exited early; flushed {flushed}"
            flushed.append(int(line))
        return len([n for n in flushed if n > 0]) >= 4

    try:
        wait_until(four_flushes, what="four non-empty flushes from the child", timeout=60.0)
        time.sleep(0.03)  # land between flushes, while chunks are being written
    finally:
        child.send_signal(signal.SIGKILL)
        child.wait(10)
    assert child.returncode == -signal.SIGKILL
    last = flushed[-1]
    assert last > 0, flushed
    recording = Recording(path, kinds={MotionCommand})
    back = list(recording)
    assert len(back) >= last
    assert [m.stamp for m in back] == [float(i + 1) for i in range(len(back))]
    assert not recording.complete
    assert recording.errors and recording.errors[0].path == path
    with pytest.raises(RecordingError, match=r"killed\.mcap: at byte \d+"):
        for _ in read_recording(path):
            pass
