"""``rover-fw replay``: rerun perception and decision on a recording, e.g. with new prompts."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rover_fw.config import ConfigError, load_config


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("replay", help="rerun perception + decision on a mission recording")
    parser.add_argument("recording", help="mission .mcap written by rover-fw run/sim")
    parser.add_argument("--prompts", help="navigability prompt database YAML to try instead")
    parser.add_argument("--target-prompts", help="target prompt database YAML to try instead")
    parser.add_argument("--target", help="target text (default: the recorded mission's)")
    parser.add_argument("--config", help="rover YAML (default: the config stored in the recording)")
    parser.add_argument("--weights", help="CLIP weights (checkpoint file or ONNX export folder)")
    parser.add_argument("--out", help="folder for replay.md (default: beside the recording)")
    parser.set_defaults(func=_replay)


def _replay(args: argparse.Namespace) -> int:
    from rover_fw.perception.encoders.base import EncoderError
    from rover_fw.runtime.launch import build_clip
    from rover_fw.runtime.recording_reader import RecordingError
    from rover_fw.runtime.replay import recorded_config, replay, write_replay_report

    path = Path(args.recording)
    try:
        config = load_config(args.config) if args.config else recorded_config(path)
    except (ConfigError, RecordingError, ValueError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    prompts: dict[str, object] = {}
    if args.prompts:
        prompts["navigability"] = args.prompts
    if args.target_prompts:
        prompts["target"] = args.target_prompts
    if args.target:
        prompts["target_text"] = args.target
    target = args.target or config.prompts.target_text or ""
    pipeline = {"weights": args.weights} if args.weights else {}
    config = config.model_copy(
        update={
            "prompts": config.prompts.model_copy(update=prompts),
            "pipeline": config.pipeline.model_copy(update=pipeline),
        }
    )
    try:
        perception = build_clip(config, target)
    except (EncoderError, ValueError, OSError) as exc:
        print(f"error: CLIP perception unavailable for the replay: {exc}", file=sys.stderr)
        return 2
    result = replay(path, config, perception)
    if not result.frames:
        print(f"error: {path}: no camera frames in the recording", file=sys.stderr)
        return 2
    report = write_replay_report(
        result,
        Path(args.out) if args.out else path.parent / "replay",
        config.target_lock.detect_threshold,
    )
    orig, new = result.sightings(config.target_lock.detect_threshold)
    print(
        f"{len(result.frames)} frames replayed; decisions changed: "
        f"{result.commands_changed()}; target seen in {orig} -> {new} frames"
    )
    print(f"report: {report}")
    return 0
