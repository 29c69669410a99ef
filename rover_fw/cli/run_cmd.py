"""``rover-fw run``: a mission on the rover's real devices."""

from __future__ import annotations

import argparse
import re
import sys
from datetime import UTC, datetime

from rover_fw.cli.mission_args import add_mission_arguments, load_mission_config, out_dir


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("run", help="run a mission on the rover's devices (config devices)")
    add_mission_arguments(parser, config_required=True)
    parser.add_argument("--weights", help="CLIP weights: checkpoint file or ONNX export folder")
    parser.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    overrides: dict[str, dict] = {"prompts": {"target_text": args.target}}
    if args.weights:
        overrides["pipeline"] = {"weights": args.weights}
    config = load_mission_config(args, overrides)
    if config is None:
        return 2
    if config.pipeline.perception == "oracle":
        print(
            "error: pipeline.perception oracle exists only in simulation (rover-fw sim)",
            file=sys.stderr,
        )
        return 2
    from hal.devicestring import DeviceStringError
    from hal.registry import BackendUnavailableError
    from rover_fw.runtime.devices import DeviceSet
    from rover_fw.runtime.launch import PerceptionUnavailableError, run_mission

    try:
        devices = DeviceSet.from_config(config)
    except (DeviceStringError, BackendUnavailableError, OSError, ValueError) as exc:
        print(f"error: cannot open the devices: {exc}", file=sys.stderr)
        return 2
    slug = re.sub(r"[^A-Za-z0-9]+", "-", args.target).strip("-")[:30]
    folder = out_dir(args, f"{datetime.now(UTC):%Y%m%d-%H%M%S}-{slug}")
    try:
        result = run_mission(
            config,
            devices,
            target=args.target,
            out_dir=folder,
            timeout_s=args.timeout or config.limits.time_limit_s,
            gcs=not args.no_gcs,
        )
    except PerceptionUnavailableError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    finally:
        devices.close()
    s = result.summary
    print(f"{s.outcome}: {s.reason}; {s.path_length_m:.1f} m in {s.duration_s:.1f} s")
    print(f"report: {result.report}")
    if result.recording is not None:
        print(f"recording: {result.recording}")
    return 0 if s.success else 1
