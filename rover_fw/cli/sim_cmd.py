"""``rover-fw sim``: the whole firmware against simulated devices in a world from a ROS map."""

from __future__ import annotations

import argparse
import logging
import math
import sys
from pathlib import Path

from rover_fw.cli.mission_args import add_mission_arguments, load_mission_config, out_dir

log = logging.getLogger(__name__)


def _floats(text: str, n: tuple[int, ...], what: str) -> tuple[float, ...] | str:
    """``X,Y[,YAW]`` numbers, or a place name from the map's places file."""
    parts = text.split(",")
    if len(parts) == 1 and not _is_number(parts[0]):
        return text
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{what} {text!r}: expected numbers or a place") from None
    if len(values) not in n:
        raise argparse.ArgumentTypeError(
            f"{what} {text!r}: expected {' or '.join(map(str, n))} comma-separated numbers"
        )
    return values


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def parse_start(text: str) -> tuple[float, ...] | str:
    """``--start``: ``X,Y[,YAW_DEG]`` (the yaw returned in radians) or a place name."""
    value = _floats(text, (2, 3), "--start")
    if isinstance(value, tuple) and len(value) == 3:
        return (value[0], value[1], math.radians(value[2]))
    return value


def parse_target_at(text: str) -> tuple[float, ...] | str:
    """``--target-at``: ``X,Y`` or a place name."""
    return _floats(text, (2,), "--target-at")


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("sim", help="run a mission against the simulated rover on a map")
    parser.add_argument("--map", required=True, help="ROS map_server YAML")
    add_mission_arguments(parser, config_required=False)
    parser.add_argument(
        "--start",
        type=parse_start,
        default=None,
        help="X,Y[,YAW_DEG] in map metres, or a place name (default: the map's start)",
    )
    parser.add_argument(
        "--target-at",
        type=parse_target_at,
        default="target",
        help="X,Y or a place name for the teddy bear (default: place 'target')",
    )
    parser.add_argument(
        "--perception",
        choices=["clip", "oracle", "auto"],
        default=None,
        help="perception source (default pipeline.perception; oracle is sim-only)",
    )
    parser.add_argument("--seed", type=int, default=None, help="simulation seed")
    parser.add_argument(
        "--rtf",
        type=float,
        default=None,
        help="real-time factor of the simulation (default sim.real_time_factor)",
    )
    parser.add_argument(
        "--lockstep",
        action="store_true",
        help="in-process devices on one thread, as fast as the host allows and repeatable "
        "(sim.mode lockstep; default: real drivers over the simulated wires)",
    )
    parser.set_defaults(func=_sim)


def _sim(args: argparse.Namespace) -> int:
    overrides: dict[str, dict] = {"prompts": {"target_text": args.target}}
    if args.perception:
        overrides["pipeline"] = {"perception": args.perception}
    sim: dict = {}
    if args.seed is not None:
        sim["seed"] = args.seed
    if args.rtf is not None:
        sim["real_time_factor"] = args.rtf
    if args.lockstep:
        sim["mode"] = "lockstep"
    if sim:
        overrides["sim"] = sim
    config = load_mission_config(args, overrides)
    if config is None:
        return 2
    config = config.with_live_view_default(True)  # the live view is on in simulation
    from rover_fw.eval.sim_mission import SimSetupError, run_sim_mission
    from rover_fw.runtime.launch import PerceptionUnavailableError

    try:
        result = run_sim_mission(
            config,
            args.map,
            target=args.target,
            out_dir=out_dir(args, Path(args.map).stem + "-sim"),
            timeout_s=args.timeout or config.limits.time_limit_s,
            start=args.start,
            target_at=args.target_at,
            gcs=not args.no_gcs,
        )
    except (PerceptionUnavailableError, SimSetupError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    s = result.summary
    print(
        f"{s.outcome}: {s.reason}; {s.path_length_m:.1f} m in {s.duration_s:.1f} s "
        f"[{s.perception_source}]"
    )
    print(f"report: {result.report}")
    if result.recording is not None:
        print(f"recording: {result.recording}")
    return 0 if s.success else 1
