"""``rover-fw install``: a release from an unpacked bundle, or ``--rollback`` to the previous.

``./install.sh`` in the bundle runs this once it has built the release's venv offline;
docs/deploying.md has the whole sequence. Exit 0: the service runs the new release;
3: installed but the doctor failed (the service stays on the old release, or is not
started on a first install); 2: nothing changed.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rover_fw.deploy.layout import DEFAULT_PREFIX


def add_layout_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--prefix", default=str(DEFAULT_PREFIX), help=f"releases go here (default {DEFAULT_PREFIX})"
    )
    parser.add_argument(
        "--root",
        default="/",
        help="system files (units, udev rules) go under this root; anything but / only "
        "writes them, for inspection (default /)",
    )


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("install", help="install an unpacked bundle on the rover, or roll back")
    add_layout_arguments(parser)
    parser.add_argument("--bundle", default=".", help="the unpacked bundle (default: here)")
    parser.add_argument(
        "--target", help="mission target of the service (default: prompts.target_text)"
    )
    parser.add_argument(
        "--skip-doctor", action="store_true", help="switch to the new release without the doctor"
    )
    parser.add_argument(
        "--timeout", type=float, default=5.0, help="seconds each device gets in the doctor (5)"
    )
    parser.add_argument(
        "--rollback", action="store_true", help="return to the previous release and restart"
    )
    parser.set_defaults(func=_install)


def _install(args: argparse.Namespace) -> int:
    from rover_fw.cli.doctor_cmd import diagnose
    from rover_fw.deploy.install import Host, InstallError, install, rollback
    from rover_fw.deploy.layout import Layout, LayoutError
    from rover_fw.deploy.system_files import TargetTextError

    try:
        layout = Layout(Path(args.prefix).absolute(), Path(args.root).absolute())
        host = Host(layout.live)
        if args.rollback:
            outcome = rollback(layout, host)
        else:
            outcome = install(
                Path(args.bundle).absolute(),
                layout,
                host,
                target=args.target,
                doctor=None
                if args.skip_doctor
                else lambda config: diagnose(config, "the release's rover.yaml", args.timeout),
            )
    except (InstallError, LayoutError, TargetTextError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(outcome.message)
    return 0 if outcome.started else 3
