"""``rover-fw doctor``: what on this rover is fine, what is missing, and the fix for each."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from rich.console import Console

from rover_fw.config import ConfigError, RoverConfig, load_config
from rover_fw.config.loader import DEFAULT_CONFIG
from rover_fw.deploy.layout import running_release

if TYPE_CHECKING:
    from rover_fw.deploy.doctor import Report


def default_config() -> str:
    """The installed release's config when run from its venv, else the shipped defaults."""
    release = running_release()
    return str(release / "rover.yaml" if release is not None else DEFAULT_CONFIG)


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "doctor",
        help="check every configured device, the models, disk and clock; exit 1 if it cannot drive",
        description="Run with the rover-fw service stopped: it holds the serial ports and camera.",
    )
    parser.add_argument("--config", default=None, help="rover YAML (default: the installed one)")
    parser.add_argument(
        "--timeout", type=float, default=5.0, help="seconds each device gets to answer (5)"
    )
    parser.set_defaults(func=_doctor)


def diagnose(config: RoverConfig, source: str, timeout_s: float) -> bool:
    """Run every check on ``config`` (read from ``source``), print the table; can it drive?"""
    from rover_fw.deploy.doctor import Check, Report, Status, run_doctor

    found = run_doctor(config, timeout_s=timeout_s)
    return _show(Report((Check("config", Status.OK, f"{source} is valid"), *found.checks)))


def _show(report: Report) -> bool:
    console = Console()
    console.print(report.table())
    console.print(report.verdict())
    return report.can_drive


def _doctor(args: argparse.Namespace) -> int:
    from rover_fw.deploy.doctor import Check, Report, Status

    path = args.config or default_config()
    try:
        config = load_config(path)
    except ConfigError as exc:
        check = Check("config", Status.FAIL, str(exc), f"rover-fw config check {path}")
        return 0 if _show(Report((check,))) else 1
    return 0 if diagnose(config, path, args.timeout) else 1
