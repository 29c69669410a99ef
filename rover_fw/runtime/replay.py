"""Replay a recorded mission: rerun perception and decision, report what would change.

The recorded frames go through a (possibly different) perception source, e.g. new
prompt databases, and a fresh :class:`statemachine.Mission` decides on them with the
recorded poses as odometry. The replay is open-loop: the rover's motion is the
recorded one, so the report compares, frame by frame, the scores and the command
the mission would have given, and the state sequence it would have gone through.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from hal.perception import Perception
from hal.types import Attitude, Frame, MotionCommand, Pose
from rover_fw.config.schema import RoverConfig
from rover_fw.runtime.channels import RunMetadata
from rover_fw.runtime.channels.records import StateTransition
from rover_fw.runtime.firmware import PerceptionSource
from rover_fw.runtime.recording_reader import Recording
from statemachine import Mission

#: a command differs when its velocity differs by this much (m/s) or its yaw rate (rad/s)
SPEED_TOLERANCE = 0.1
YAW_RATE_TOLERANCE = 0.2


@dataclass
class FrameComparison:
    seq: int
    stamp: float
    new: Perception
    new_command: MotionCommand
    original: Perception | None = None
    original_command: MotionCommand | None = None


@dataclass
class ReplayResult:
    path: Path
    frames: list[FrameComparison] = field(default_factory=list)
    original_transitions: list[StateTransition] = field(default_factory=list)
    replayed_transitions: list[tuple[float, str, str, str]] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)
    original_source: str = "unknown"

    def compared(self) -> list[FrameComparison]:
        return [f for f in self.frames if f.original is not None]

    def mean_abs_change(self, grid: str) -> float:
        pairs = self.compared()
        if not pairs:
            return float("nan")
        return float(
            np.mean(
                [np.abs(getattr(f.new, grid) - getattr(f.original, grid)).mean() for f in pairs]
            )
        )

    def commands_changed(self) -> int:
        return sum(
            1
            for f in self.frames
            if f.original_command is not None and _differs(f.new_command, f.original_command)
        )

    def sightings(self, threshold: float) -> tuple[int, int]:
        """Frames with the target seen (any tile above ``threshold``): original, replayed."""
        orig = sum(1 for f in self.compared() if float(f.original.target.max()) >= threshold)
        new = sum(1 for f in self.frames if float(f.new.target.max()) >= threshold)
        return orig, new


def _differs(a: MotionCommand, b: MotionCommand) -> bool:
    return (
        math.hypot(a.vx - b.vx, a.vy - b.vy) > SPEED_TOLERANCE
        or abs(a.yaw_rate - b.yaw_rate) > YAW_RATE_TOLERANCE
    )


def recorded_config(path: str | Path) -> RoverConfig:
    """The rover config stored in a recording's run metadata."""
    for record in Recording(path, kinds={RunMetadata}):
        if isinstance(record, RunMetadata) and "config" in record.values:
            return RoverConfig.model_validate(record.config_dict())
    raise ValueError(f"{path}: no run metadata with the rover config")


class _PoseTrack:
    """Recorded poses by stamp, for the newest pose at or before a frame."""

    def __init__(self) -> None:
        self.stamps: list[float] = []
        self.poses: list[Pose] = []

    def add(self, pose: Pose) -> None:
        self.stamps.append(pose.stamp)
        self.poses.append(pose)

    def at(self, stamp: float) -> Pose | None:
        i = bisect.bisect_right(self.stamps, stamp) - 1
        return self.poses[i] if i >= 0 else None


def replay(
    path: str | Path,
    config: RoverConfig,
    perception: PerceptionSource,
    progress: Callable[[int], None] | None = None,
) -> ReplayResult:
    """Rerun ``perception`` and a fresh mission on every recorded frame of ``path``."""
    result = ReplayResult(Path(path))
    recording = Recording(path)
    mission = Mission(config)
    perception.reset_mission()
    poses = _PoseTrack()
    by_seq: dict[int, FrameComparison] = {}
    originals: dict[float, MotionCommand] = {}  # recorded decisions by source stamp
    started = False
    for record in recording:
        if isinstance(record, Pose):
            poses.add(record)
        elif isinstance(record, StateTransition):
            result.original_transitions.append(record)
        elif isinstance(record, Perception):
            result.original_source = record.source
            entry = by_seq.get(record.seq)  # recorded after its frame; None if it was dropped
            if entry is not None:
                entry.original = record
        elif isinstance(record, MotionCommand) and record.source_stamp is not None:
            originals[record.source_stamp] = record
        elif isinstance(record, Frame):
            if not started:
                mission.start(now=record.stamp)
                started = True
            new = perception.correlate(perception.infer(perception.preprocess(record)))
            pose = poses.at(record.stamp)
            attitude = (
                Attitude(0.0, 0.0, pose.yaw, pose.yaw_rate, pose.stamp)
                if pose is not None
                else None
            )
            command = mission.step(new, pose, attitude, halted=False, now=record.stamp)
            entry = FrameComparison(record.seq, record.stamp, new, command)
            by_seq[record.seq] = entry
            result.frames.append(entry)
            if progress is not None:
                progress(len(result.frames))
    for entry in result.frames:
        entry.original_command = originals.get(entry.stamp)
    result.replayed_transitions = [(r.time, r.source, r.dest, r.reason) for r in mission.history]
    result.errors = [str(e) for e in recording.errors]
    return result


def _plot(result: ReplayResult, out: Path) -> None:
    fig = Figure(figsize=(8, 4.5), dpi=110)
    top, bottom = fig.subplots(2, 1, sharex=True)
    t0 = result.frames[0].stamp if result.frames else 0.0
    t = [f.stamp - t0 for f in result.frames]
    near_centre = (0, result.frames[0].new.cols // 2) if result.frames else (0, 0)
    top.plot(t, [float(f.new.navigability[near_centre]) for f in result.frames], label="replayed")
    orig = [
        (f.stamp - t0, float(f.original.navigability[near_centre]))
        for f in result.frames
        if f.original is not None
    ]
    if orig:
        top.plot(*zip(*orig, strict=True), label=f"recorded ({result.original_source})", alpha=0.7)
    top.set_ylabel("navigability\nnear centre")
    top.set_ylim(-1.05, 1.05)
    top.legend(fontsize=7)
    bottom.plot(t, [float(f.new.target.max()) for f in result.frames], label="replayed")
    orig = [
        (f.stamp - t0, float(f.original.target.max()))
        for f in result.frames
        if f.original is not None
    ]
    if orig:
        bottom.plot(*zip(*orig, strict=True), label="recorded", alpha=0.7)
    bottom.set_ylabel("target\nbest tile")
    bottom.set_ylim(-1.05, 1.05)
    bottom.set_xlabel("time in the recording [s]")
    fig.tight_layout()
    fig.savefig(out)


def _fmt(v: float, digits: int = 3) -> str:
    return "n/a" if not math.isfinite(v) else f"{v:.{digits}f}"


def write_replay_report(result: ReplayResult, folder: Path, detect_threshold: float) -> Path:
    """``replay.md`` and ``replay.png`` describing what the replay would change."""
    folder.mkdir(parents=True, exist_ok=True)
    if result.frames:
        _plot(result, folder / "replay.png")
    orig_seen, new_seen = result.sightings(detect_threshold)
    decided = sum(1 for f in result.frames if f.original_command is not None)
    final_orig = result.original_transitions[-1].dest if result.original_transitions else "n/a"
    final_new = result.replayed_transitions[-1][2] if result.replayed_transitions else "n/a"
    nav_change = _fmt(result.mean_abs_change("navigability"))
    lines = [
        f"# Replay of {result.path.name}",
        "",
        "Open-loop replay: recorded frames and poses, new perception and a fresh mission.",
        "",
        "| what | recorded | replayed |",
        "|---|---|---|",
        f"| perception | {result.original_source} | clip |",
        f"| frames | {len(result.compared())} with scores | {len(result.frames)} |",
        f"| frames with the target seen (>= {detect_threshold}) | {orig_seen} | {new_seen} |",
        f"| state transitions | {len(result.original_transitions)} | "
        f"{len(result.replayed_transitions)} |",
        f"| final state | {final_orig} | {final_new} |",
        "",
        "| change | value |",
        "|---|---|",
        f"| mean abs change of navigability per tile | {nav_change} |",
        f"| mean abs change of target per tile | {_fmt(result.mean_abs_change('target'))} |",
        f"| decisions that would change (of {decided} recorded) | {result.commands_changed()} |",
        "",
    ]
    if result.frames:
        lines += ["![scores](replay.png)", ""]
    lines += ["## Replayed transitions", "", "| t [s] | from | to | why |", "|---|---|---|---|"]
    t0 = result.frames[0].stamp if result.frames else 0.0
    lines += [
        f"| {t - t0:.2f} | {a} | {b} | {why} |" for t, a, b, why in result.replayed_transitions
    ]
    if result.errors:
        lines += ["", "## Recording damage", ""] + [f"- {e}" for e in result.errors]
    out = folder / "replay.md"
    out.write_text("\n".join(lines) + "\n")
    return out
