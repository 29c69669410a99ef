"""``rover-fw uninstall``: remove what ``rover-fw install`` created (docs/deploying.md)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rover_fw.cli.install_cmd import add_layout_arguments


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("uninstall", help="remove the service, rules, units and releases")
    add_layout_arguments(parser)
    parser.add_argument(
        "--purge",
        action="store_true",
        help="also the state (mission recordings, caches) and the service user",
    )
    parser.set_defaults(func=_uninstall)


def _uninstall(args: argparse.Namespace) -> int:
    from rover_fw.deploy.install import Host, uninstall
    from rover_fw.deploy.layout import Layout, LayoutError

    try:
        layout = Layout(Path(args.prefix).absolute(), Path(args.root).absolute())
        removed = uninstall(layout, Host(layout.live), purge=args.purge)
    except (LayoutError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    for path in removed:
        print(f"removed {path}")
    if not args.purge:
        print("kept the mission recordings and caches (--purge removes them)")
    return 0
