"""``rover-fw config``: check a rover YAML and list the accepted device strings."""

from __future__ import annotations

import argparse
import sys

import yaml

from hal.registry import KINDS, schemes
from rover_fw.config import ConfigError, load_config


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("config", help="check configuration files")
    actions = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    check = actions.add_parser("check", help="validate FILE and print the resolved config")
    check.add_argument("file", help="rover YAML")
    check.set_defaults(func=_check)
    listing = actions.add_parser("devices", help="list the accepted device string forms")
    listing.set_defaults(func=_devices)


def _check(args: argparse.Namespace) -> int:
    try:
        config = load_config(args.file)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"# {args.file}: valid; resolved configuration (defaults filled in)")
    print(yaml.safe_dump(config.model_dump(mode="json"), sort_keys=False), end="")
    return 0


def _devices(args: argparse.Namespace) -> int:
    for kind in KINDS:
        print(f"{kind}:")
        for scheme in schemes(kind):
            print(f"  {scheme.syntax:<72} e.g. {scheme.example}")
    return 0
