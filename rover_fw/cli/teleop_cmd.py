"""``rover-fw teleop --connect URL``: drive a running rover from the keyboard."""

from __future__ import annotations

import argparse
import os
import sys
import termios
import tty

from rich.console import Console

from rover_fw.config.gcs_endpoint import SYNTAX, EndpointError, parse_endpoint
from rover_fw.runtime.gcs.signing import SigningKeyError, load_key
from rover_fw.teleop.drive import DEFAULT_SPEED, HELP, SPEED_STEPS


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "teleop",
        help="drive a running rover from the keyboard (MAVLink MANUAL_CONTROL)",
        description=f"Keys: {HELP}. No key for --deadman seconds sends zero.",
    )
    parser.add_argument(
        "--connect",
        required=True,
        metavar="URL",
        help=f"the rover's ground-station link as seen from here: {SYNTAX} "
        "(e.g. udpout:127.0.0.1:14551 when the rover listens with udpin)",
    )
    parser.add_argument("--rate", type=float, default=20.0, help="MANUAL_CONTROL rate, Hz (20)")
    parser.add_argument("--deadman", type=float, default=0.5, help="seconds per key press (0.5)")
    parser.add_argument(
        "--speed", type=float, default=DEFAULT_SPEED, choices=SPEED_STEPS, help="start speed step"
    )
    parser.add_argument("--signing-key", help="64 hex digits or a key file (as gcs.signing_key)")
    parser.add_argument("--link-id", type=int, default=1, help="signing link id of this end (1)")
    parser.add_argument("--target-system", type=int, help="rover system id (default: first seen)")
    parser.add_argument("--max-time", type=float, help="quit after this many seconds")
    parser.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from rover_fw.teleop.client import TeleopClient
    from rover_fw.teleop.drive import DriveKeys
    from rover_fw.teleop.session import TeleopSession

    try:
        parse_endpoint(args.connect)
        key = load_key(args.signing_key) if args.signing_key else None
    except (EndpointError, SigningKeyError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if not 0 < args.rate <= 100 or not 0 < args.deadman <= 5:
        print("error: --rate must be in (0, 100] Hz and --deadman in (0, 5] s", file=sys.stderr)
        return 2
    fd = sys.stdin.fileno()
    if not os.isatty(fd):
        print("error: teleop reads single key presses: stdin must be a terminal", file=sys.stderr)
        return 2
    client = TeleopClient(
        args.connect, key=key, link_id=args.link_id, target_system=args.target_system
    )
    session = TeleopSession(
        client, DriveKeys(args.deadman, args.speed), url=args.connect, rate_hz=args.rate
    )
    saved = termios.tcgetattr(fd)
    try:
        tty.setcbreak(fd)  # one key at a time, no echo; Ctrl-C still interrupts
        session.run(fd, Console(), max_time_s=args.max_time)
    except KeyboardInterrupt:
        pass
    finally:
        termios.tcsetattr(fd, termios.TCSADRAIN, saved)
        client.close()
    return 0
