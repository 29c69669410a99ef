"""``rover-fw diagram``: draw the mission state machine to an image file."""

from __future__ import annotations

import argparse
import sys


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("diagram", help="draw the mission state machine (needs graphviz)")
    parser.add_argument(
        "--out", required=True, help="output file; its suffix picks the format (.png, .svg, .pdf)"
    )
    parser.set_defaults(func=_diagram)


def _diagram(args: argparse.Namespace) -> int:
    from statemachine.diagram import DotNotFoundError, render  # keeps `rover-fw --help` fast

    try:
        out = render(args.out)
    except DotNotFoundError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"error: cannot write {args.out}: {exc}", file=sys.stderr)
        return 2
    print(out)
    return 0
