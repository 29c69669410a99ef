"""``rover-fw prompts show FILE [--target TEXT]``: the expanded prompts of a database, by set."""

from __future__ import annotations

import argparse
import sys

from rover_fw.middleware.prompts import PromptDatabase, PromptError, load_database


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("prompts", help="inspect prompt databases")
    actions = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    show = actions.add_parser("show", help="print the prompts FILE expands to, by set")
    show.add_argument("file", help="database YAML, or builtin:navigability / builtin:target")
    show.add_argument("--target", help="target text filling <target> (e.g. 'a brown teddy bear')")
    show.set_defaults(func=_show)


def render(db: PromptDatabase) -> str:
    """The listing ``prompts show`` prints (also pasted into docs/perception.md)."""
    lines = [f"# {db.name}: {db.description}" if db.description else f"# {db.name}"]
    lines.append(f"# source: {db.source}")
    for label, prompts in (("positive", db.positive), ("negative", db.negative)):
        lines.append(f"{label} ({len(prompts)}):")
        lines += [f"  {p}" for p in prompts]
    return "\n".join(lines) + "\n"


def _show(args: argparse.Namespace) -> int:
    try:
        db = load_database(args.file, target=args.target)
    except PromptError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    sys.stdout.write(render(db))
    return 0
