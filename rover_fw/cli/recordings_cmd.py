"""``rover-fw recordings prune``: keep the mission folders within their disk budget.

The service runs it before every mission (docs/deploying.md); the budget is
``deploy.recordings_budget_gb`` of the installed config unless ``--budget-gb`` says.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rover_fw.cli.doctor_cmd import default_config
from rover_fw.config import ConfigError, load_config


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("recordings", help="manage mission recordings on the rover")
    actions = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    prune = actions.add_parser("prune", help="delete the oldest mission folders beyond the budget")
    prune.add_argument("folder", nargs="?", default="out", help="mission folders (default out)")
    prune.add_argument("--budget-gb", type=float, help="default: deploy.recordings_budget_gb")
    prune.add_argument("--config", help="rover YAML (default: the installed one)")
    prune.add_argument("--keep", type=int, default=1, help="newest folders always kept (1)")
    prune.add_argument("--dry-run", action="store_true", help="only list what would go")
    prune.set_defaults(func=_prune)


def _prune(args: argparse.Namespace) -> int:
    from rover_fw.deploy.rotation import prune

    budget = args.budget_gb
    if budget is None:
        try:
            budget = load_config(args.config or default_config()).deploy.recordings_budget_gb
        except ConfigError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
    removed = prune(
        Path(args.folder), int(budget * 1e9), keep=max(args.keep, 0), dry_run=args.dry_run
    )
    verb = "would delete" if args.dry_run else "deleted"
    for entry in removed:
        print(f"{verb} {entry.path} ({entry.size / 1e6:.0f} MB)")
    print(f"{verb} {len(removed)} entries, {sum(e.size for e in removed) / 1e6:.0f} MB")
    return 0
