"""Run a simulated ESC node in its own process: ``python -m sim_hal.esc --help``.

It prints one JSON line per report period (elapsed s, motor rpm and setpoint per
ESC id, commands and statuses so far) and exits after ``--duration`` seconds. On
``udp_multicast`` it refuses to run in the host network namespace (multicast
would leave through the default interface) unless ``--allow-host-network``; run it
with ``ip netns exec NS python -m sim_hal.esc ...`` instead.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from drivers.esc.can_link import bus_opener
from sim_hal.esc.dronecan_node import SimDroneCanEscNode
from sim_hal.esc.motor import MotorParams
from sim_hal.esc.netns import isolated_network
from sim_hal.esc.node import SimEscNode, SimEscParams
from sim_hal.esc.vesc_node import SimVescNode

MAX_DURATION_S = 600.0


def _ids(text: str) -> tuple[int, ...]:
    try:
        return tuple(int(part, 0) for part in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not comma-separated integers") from None


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m sim_hal.esc", description=__doc__)
    parser.add_argument("--protocol", choices=("dronecan", "vesc"), required=True)
    parser.add_argument(
        "--interface", choices=("virtual", "udp_multicast", "socketcan"), required=True
    )
    parser.add_argument("--channel", required=True, help="bus name, multicast group or can0")
    parser.add_argument("--port", type=int, default=43113, help="udp_multicast port")
    parser.add_argument("--esc-ids", type=_ids, default=(0, 1, 2, 3))
    parser.add_argument("--node-id", type=int, default=20, help="DroneCAN node id")
    parser.add_argument("--pole-pairs", type=int, default=7, help="VESC motor pole pairs")
    parser.add_argument("--max-rpm", type=float, default=30000.0)
    parser.add_argument("--time-constant", type=float, default=0.15, help="motor tau (s)")
    parser.add_argument("--noise", type=float, default=15.0, help="rpm noise per sqrt(s)")
    parser.add_argument("--status-hz", type=float, default=20.0)
    parser.add_argument("--command-timeout", type=float, default=0.3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--duration", type=float, required=True, help="seconds, at most 600")
    parser.add_argument("--report-hz", type=float, default=10.0)
    parser.add_argument("--allow-host-network", action="store_true")
    return parser


def build_node(args: argparse.Namespace) -> SimEscNode:
    kwargs: dict[str, object] = {}
    if args.interface == "udp_multicast":
        kwargs = {"port": args.port, "fd": False}
    opener = bus_opener(args.interface, args.channel, **kwargs)
    params = SimEscParams(
        esc_ids=args.esc_ids,
        motor=MotorParams(
            max_motor_rpm=args.max_rpm,
            time_constant_s=args.time_constant,
            rpm_noise_std=args.noise,
        ),
        status_rate_hz=args.status_hz,
        command_timeout_s=args.command_timeout,
        seed=args.seed,
    )
    if args.protocol == "dronecan":
        return SimDroneCanEscNode(opener, params, node_id=args.node_id)
    return SimVescNode(opener, params, pole_pairs=args.pole_pairs)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if not 0 < args.duration <= MAX_DURATION_S:
        print(f"--duration {args.duration} must be in (0, {MAX_DURATION_S:g}]", file=sys.stderr)
        return 2
    if args.interface == "udp_multicast" and not isolated_network() and not args.allow_host_network:
        print(
            "refusing udp_multicast where interfaces besides loopback exist (multicast would "
            "leave the machine): run inside `ip netns exec NS` (or pass --allow-host-network)",
            file=sys.stderr,
        )
        return 2
    node = build_node(args).start()
    start = time.monotonic()
    period = 1.0 / args.report_hz
    try:
        while (elapsed := time.monotonic() - start) < args.duration:
            report = {
                "t": round(elapsed, 3),
                "rpm": {str(k): round(v, 1) for k, v in node.motor_rpms().items()},
                "target": {str(k): round(node.target_rpm(k), 1) for k in node.params.esc_ids},
                "commands": node.commands_received,
                "statuses": node.statuses_sent,
            }
            print(json.dumps(report), flush=True)
            time.sleep(min(period, max(0.0, args.duration - elapsed)))
    finally:
        node.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
