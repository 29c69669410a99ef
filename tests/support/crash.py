"""``rover-fw sim`` missions killed with SIGKILL, and a judge of what each leaves behind.

Shared by ``python -m tests.measure.crash_safety`` (20 missions) and the slow test
``tests/e2e/test_crash_safety.py`` (2). Each mission is a child process, exactly the
command a user runs (oracle perception, the live view off, no GCS), killed at a random
moment after its recording appeared. Then:

- :func:`judge_crash`: the recording opens; it holds everything up to about the last
  second before the kill: the recorder's last write reached the file at most
  :data:`LOSS_BOUND_S` before the kill (wall clock, the file's mtime) and every record
  up to the cut reads back (the only damage is the cut at its end); nothing is missing
  in the middle (no gap in the 50 Hz wheel commands longer than :data:`GAP_BOUND_S`).
  Wall time, not the records' stamps: simulated time may run behind the wall clock
  when the host is slow.
- :func:`restart_after`: the firmware is started again (as systemd does after a crash),
  its recording read while it runs until it has driven, then it is killed too;
  :func:`judge_start` checks that no non-zero wheel command went out while any check
  held, the start-up holds (no scan, no FC, no telemetry, no pose yet) included.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from itertools import pairwise
from pathlib import Path

from hal.types import LaserScan, WheelCommand
from rover_fw.runtime.channels import RUN_METADATA, RunMetadata, TimeBase
from rover_fw.runtime.recording_reader import Recording
from rover_fw.runtime.trips import EventKind, SupervisorEvent

from .polling import wait_until

#: the recorder's last write may be at most this much older than the kill ("the last second")
LOSS_BOUND_S = 1.0
#: a longer pause between two wheel commands is a hole in the recording
GAP_BOUND_S = 1.0
TARGET = "a brown teddy bear"
#: the child's config: no live view (its port), a smaller camera (lighter rendering)
CONFIG = "live_view: {enabled: false}\ncamera: {width: 320, height: 240}\n"
START_TIMEOUT_S = 120.0  # the child's start-up (imports, world, renderer) on 2 busy cores


@dataclass
class Crash:
    """One mission killed at ``kill_after_s`` after its recording appeared."""

    folder: Path
    kill_after_s: float
    recording: Path | None = None
    killed_ns: int | None = None  # wall clock at the kill; None when it had ended before
    exit_code: int | None = None


@dataclass
class Verdict:
    """What the judge found; ``problems`` empty means it passed."""

    records: int = 0
    since_write_s: float | None = None  # kill minus the file's last write (wall clock)
    unread_bytes: int = 0  # after the last whole record: the chunk being written at the kill
    lag_s: float | None = None  # the last write minus the newest record, on the run's time base
    max_gap_s: float = 0.0
    errors: list[str] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)


def _child(folder: Path, map_path: Path, seed: int) -> subprocess.Popen[bytes]:
    folder.mkdir(parents=True, exist_ok=True)
    config = folder.parent / f"{folder.name}.yaml"
    config.write_text(CONFIG)
    argv = [sys.executable, "-m", "rover_fw", "sim", "--map", str(map_path), "--target", TARGET]
    argv += ["--perception", "oracle", "--seed", str(seed), "--no-gcs", "--timeout", "120"]
    argv += ["--out", str(folder), "--config", str(config)]
    log = (folder.parent / f"{folder.name}.log").open("wb")
    try:
        return subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT)
    finally:
        log.close()  # the child holds its own copy


def _recording(folder: Path, child: subprocess.Popen[bytes]) -> Path | None:
    """The recording once the child has created it; None when the child exited without one."""

    def found() -> Path | bool | None:
        paths = sorted(folder.glob("*.mcap"))
        if paths:
            return paths[0]
        return True if child.poll() is not None else None

    got = wait_until(found, what=f"a recording in {folder}", timeout=START_TIMEOUT_S)
    return got if isinstance(got, Path) else None


def _kill(child: subprocess.Popen[bytes]) -> int | None:
    """SIGKILL now; the wall time of the kill, or None when the child had already ended."""
    if child.poll() is not None:
        return None
    killed = time.time_ns()
    os.kill(child.pid, signal.SIGKILL)
    child.wait(30)
    return killed


def crash(folder: Path, map_path: Path, seed: int, kill_after_s: float) -> Crash:
    """Run one mission and SIGKILL it ``kill_after_s`` after its recording appeared."""
    child = _child(folder, map_path, seed)
    run = Crash(folder, kill_after_s)
    try:
        run.recording = _recording(folder, child)
        if run.recording is not None:
            deadline = time.monotonic() + kill_after_s
            while child.poll() is None and time.monotonic() < deadline:
                time.sleep(0.01)
        run.killed_ns = _kill(child)
    finally:
        if child.poll() is None:
            child.kill()
        run.exit_code = child.wait(30)
    return run


def _time_base(recording: Recording) -> TimeBase | None:
    run = recording.metadata.get(RUN_METADATA)
    if run is None:
        return None
    return TimeBase(float(run["started_clock_s"]), int(run["started_wall_ns"]))


def judge_crash(run: Crash) -> Verdict:
    """The recording of a killed mission against the rules in the module docstring."""
    verdict = Verdict()
    if run.recording is None:
        verdict.problems.append(
            f"the mission left no recording (exit code {run.exit_code}, see {run.folder}.log)"
        )
        return verdict
    recording = Recording(run.recording)
    stamps: list[float] = []
    for record in recording:
        verdict.records += 1
        if isinstance(record, WheelCommand):
            stamps.append(record.stamp)
    verdict.errors = [e.problem for e in recording.errors]
    damage = {k: n for k, n in recording.health.snapshot().items() if k != "truncated"}
    if damage or recording.health.snapshot().get("truncated", 0) > 1:
        verdict.problems.append(f"damage besides the cut at the end: {verdict.errors}")
    if run.killed_ns is None and not recording.complete:
        verdict.problems.append("the mission ended before the kill but its file is not closed")
    base = _time_base(recording)
    if base is None:
        verdict.problems.append("no run metadata in the recording")
        return verdict
    verdict.max_gap_s = max((b - a for a, b in pairwise(stamps)), default=0.0)
    if verdict.max_gap_s > GAP_BOUND_S:
        verdict.problems.append(f"a {verdict.max_gap_s:.2f} s hole in the wheel commands")
    if run.killed_ns is None:
        return verdict
    stat = run.recording.stat()
    verdict.unread_bytes = stat.st_size - max(
        (e.offset for e in recording.errors), default=stat.st_size
    )
    newest = base.ns(stamps[-1]) if stamps else base.wall_origin_ns  # killed before a tick
    verdict.lag_s = (stat.st_mtime_ns - newest) / 1e9
    verdict.since_write_s = (run.killed_ns - stat.st_mtime_ns) / 1e9
    if verdict.since_write_s > LOSS_BOUND_S:
        verdict.problems.append(
            f"the last write was {verdict.since_write_s:.2f} s before the kill "
            f"(bound {LOSS_BOUND_S} s)"
        )
    return verdict


@dataclass
class Start:
    """What a firmware started after a crash did before it first drove."""

    drove_at_s: float | None = None  # the first non-zero wheel command, after the first tick
    startup_holds: list[str] = field(default_factory=list)  # checks holding at the first tick
    problems: list[str] = field(default_factory=list)


def _drove(path: Path) -> bool:
    """Whether the (growing) recording holds a non-zero wheel command yet."""
    return any(not r.is_zero() for r in Recording(path, kinds={WheelCommand}))


def restart_after(folder: Path, map_path: Path, seed: int) -> Start:
    """Start the firmware again, let it run until it has driven, kill it and judge its start."""
    child = _child(folder, map_path, seed)
    try:
        path = _recording(folder, child)
        if path is None:
            code = child.wait(30)
            return Start(problems=[f"no recording from the restart (exit code {code})"])
        wait_until(
            lambda: _drove(path) or child.poll() is not None,
            what="the restarted firmware's first motion in its recording",
            timeout=START_TIMEOUT_S,
            interval=0.5,
        )
        _kill(child)
    finally:
        if child.poll() is None:
            child.kill()
        child.wait(30)
    return judge_start(path)


def judge_start(path: Path) -> Start:
    """No non-zero wheel command while a check held, from the first tick on."""
    start = Start()
    recording = Recording(path, kinds={WheelCommand, SupervisorEvent, LaserScan, RunMetadata})
    active: set[str] = set()
    first_tick: float | None = None
    first_scan: float | None = None
    for record in recording:
        if isinstance(record, SupervisorEvent):
            if first_tick is None:  # an event comes before its tick's wheel command
                start.startup_holds.append(record.check)
            if record.kind is EventKind.TRIP:
                active.add(record.check)
            elif record.kind in (EventKind.RESUME, EventKind.RESET):
                active.discard(record.check)
        elif isinstance(record, LaserScan) and first_scan is None:
            first_scan = record.stamp
        elif isinstance(record, WheelCommand):
            first_tick = record.stamp if first_tick is None else first_tick
            if record.is_zero():
                continue
            if start.drove_at_s is None:
                start.drove_at_s = record.stamp - first_tick
                if first_scan is None or first_scan > record.stamp:
                    start.problems.append("drove before the first LiDAR scan was recorded")
            if active:
                start.problems.append(
                    f"non-zero wheels at {record.stamp - first_tick:.2f} s while "
                    f"{sorted(active)} held"
                )
    if start.drove_at_s is None:
        start.problems.append("the restarted firmware never drove (nothing to judge)")
    if not start.startup_holds:
        start.problems.append("no start-up hold recorded: the first tick saw every input?")
    return start
