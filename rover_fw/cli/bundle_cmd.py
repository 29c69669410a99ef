"""``rover-fw bundle`` (``make bundle``): the offline tarball a rover installs from.

Runs in a source checkout (it builds the project's wheel and reads constraints.txt);
docs/deploying.md walks through it.
"""

from __future__ import annotations

import argparse
import platform
import sys
from pathlib import Path

import rover_fw
from rover_fw.config.loader import DEFAULT_CONFIG

PROJECT = Path(rover_fw.__file__).resolve().parents[1]


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("bundle", help="build the offline install tarball for a rover")
    parser.add_argument(
        "--arch",
        choices=("x86_64", "aarch64"),
        default=platform.machine(),
        help="the rover's CPU (default: this machine's); aarch64 for Jetson-class boards",
    )
    parser.add_argument("--out", default="dist", help="folder for the tarball (default dist)")
    parser.add_argument(
        "--config", default=str(DEFAULT_CONFIG), help="rover YAML (default: all defaults)"
    )
    parser.add_argument(
        "--models", help="ONNX export folder (default: the config's pipeline.weights)"
    )
    parser.add_argument("--prompt-cache", help="text-embedding cache (default: prompts.cache_dir)")
    parser.add_argument(
        "--extras",
        default="",
        help="extras to ship as well, comma-separated (the rover needs none)",
    )
    parser.add_argument(
        "--glibc", default=None, help="the rover OS's glibc (default 2.35: Ubuntu 22.04, JetPack 6)"
    )
    parser.set_defaults(func=_bundle)


def _bundle(args: argparse.Namespace) -> int:
    from rover_fw.deploy.bundle import BundleError, BundleSpec, build_bundle
    from rover_fw.deploy.wheelhouse import DEFAULT_GLIBC, Target, WheelhouseError

    if not (PROJECT / "pyproject.toml").is_file() or not (PROJECT / "constraints.txt").is_file():
        print(
            f"error: rover-fw bundle runs from a source checkout; {PROJECT} is none",
            file=sys.stderr,
        )
        return 2
    try:
        spec = BundleSpec(
            target=Target(args.arch, glibc=args.glibc or DEFAULT_GLIBC),
            project=PROJECT,
            out_dir=Path(args.out),
            config=Path(args.config),
            models=Path(args.models) if args.models else None,
            prompt_cache=Path(args.prompt_cache) if args.prompt_cache else None,
            extras=tuple(e for e in args.extras.split(",") if e),
        )
        result = build_bundle(spec)
    except (BundleError, WheelhouseError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    for note in result.notes:
        print(f"note: {note}")
    print(
        f"{result.path}: {result.size / 1e6:.0f} MB, release {result.release}, "
        f"{result.wheels} wheels, models {result.models or 'none'}, "
        f"{len(result.prompt_cache)} prompt-cache files, built in {result.seconds:.0f} s"
    )
    return 0
