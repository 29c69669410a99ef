"""Arguments shared by ``rover-fw run`` and ``rover-fw sim``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rover_fw.config import ConfigError, RoverConfig, load_config


def add_mission_arguments(parser: argparse.ArgumentParser, *, config_required: bool) -> None:
    parser.add_argument("--config", required=config_required, help="rover YAML")
    parser.add_argument("--target", required=True, help='what to find, e.g. "a brown teddy bear"')
    parser.add_argument("--out", default=None, help="report folder (default out/<mission>)")
    parser.add_argument(
        "--timeout",
        type=float,
        default=None,
        help="wall seconds before the mission is stopped (default limits.time_limit_s)",
    )
    parser.add_argument("--no-gcs", action="store_true", help="do not open the ground-station link")


def load_mission_config(args: argparse.Namespace, overrides: dict[str, dict]) -> RoverConfig | None:
    """The config file (or the defaults) with the command line's overrides; None on error."""
    try:
        config = load_config(args.config) if args.config else RoverConfig()
        data = config.model_dump()
        for section, values in overrides.items():
            data[section] = {**data[section], **values}
        return RoverConfig.model_validate(data)
    except (ConfigError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return None


def out_dir(args: argparse.Namespace, default_name: str) -> Path:
    return Path(args.out) if args.out else Path("out") / default_name
