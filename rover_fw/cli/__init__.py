"""The ``rover-fw`` command line: one module per subcommand.

Each module in :data:`COMMANDS` exposes ``register(subparsers)``, which adds its
parser and sets ``func`` to a callable taking the parsed args and returning an
exit code. Subcommands appear here as their features land.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
from collections.abc import Sequence

from rover_fw import __version__

COMMANDS = (
    "rover_fw.cli.config_cmd",
    "rover_fw.cli.diagram_cmd",
    "rover_fw.cli.prompts_cmd",
    "rover_fw.cli.model_cmd",
    "rover_fw.cli.bench_cmd",
    "rover_fw.cli.teleop_cmd",
    "rover_fw.cli.run_cmd",
    "rover_fw.cli.sim_cmd",
    "rover_fw.cli.replay_cmd",
    "rover_fw.cli.bundle_cmd",
    "rover_fw.cli.install_cmd",
    "rover_fw.cli.uninstall_cmd",
    "rover_fw.cli.doctor_cmd",
    "rover_fw.cli.recordings_cmd",
    "rover_fw.cli.eval_cmd",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="rover-fw",
        description="Firmware of a VL-Explore rover: run missions, simulate, drive, evaluate.",
    )
    parser.add_argument("--version", action="version", version=f"rover-fw {__version__}")
    parser.add_argument(
        "--log-level",
        default="INFO",
        choices=["DEBUG", "INFO", "WARNING", "ERROR"],
        help="log threshold (default INFO)",
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="same as --log-level DEBUG")
    parser.add_argument("-q", "--quiet", action="store_true", help="same as --log-level WARNING")
    parser.add_argument("--log-file", help="also write the log to this file")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(name).register(sub)
    return parser


def setup_logging(args: argparse.Namespace) -> None:
    level = "DEBUG" if args.verbose else "WARNING" if args.quiet else args.log_level
    handlers: list[logging.Handler] = [logging.StreamHandler(sys.stderr)]
    if args.log_file:
        handlers.append(logging.FileHandler(args.log_file))
    logging.basicConfig(
        level=level,
        format="%(asctime)s %(levelname)-7s %(name)s: %(message)s",
        handlers=handlers,
        force=True,
    )


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    setup_logging(args)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    return int(args.func(args))
