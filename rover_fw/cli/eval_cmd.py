"""``rover-fw eval``: the classic explorers and VL-Explore on one floor plan, tables and plots.

Every (method, pair, seed) trial runs in a local process pool (or on a Ray cluster),
appended to ``OUT/results.jsonl`` as it finishes, so an interrupted sweep resumes; the
tables and figures are rebuilt from that file (docs/eval.md, "Running an evaluation").
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

DEFAULT_SEEDS = 3  # the paper ran VL-Explore three times per pair ...
DEFAULT_BASELINE_SEEDS = 200  # ... and the random walk 200 times (wall bounce: 180 headings)


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "eval", help="compare VL-Explore with the classic explorers on a map (tables, plots)"
    )
    parser.add_argument("--map", required=True, help="ROS map_server YAML")
    parser.add_argument(
        "--pairs",
        default=None,
        help="RoboSim2D manifest (SRC:/DST: name -> [x, y]); default: every ordered pair "
        "of the map's places file",
    )
    parser.add_argument(
        "--only",
        nargs="+",
        default=None,
        metavar="SRC:DST",
        help="only these pairs of the manifest (e.g. C:SW SW:C); the tables cover them alone",
    )
    parser.add_argument(
        "--methods", nargs="+", default=None, metavar="METHOD", help="default: all of them"
    )
    parser.add_argument(
        "--seeds",
        type=int,
        default=DEFAULT_SEEDS,
        help=f"VL-Explore missions per pair and variant (default {DEFAULT_SEEDS})",
    )
    parser.add_argument(
        "--baseline-seeds",
        type=int,
        default=DEFAULT_BASELINE_SEEDS,
        help=f"trials per pair of the random walk (default {DEFAULT_BASELINE_SEEDS}) and of the "
        "wall bounce (as many evenly spread headings, at most 180); the others run once",
    )
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=None, help="local processes (default: cores)")
    where.add_argument("--ray", default=None, metavar="ADDRESS", help="run on this Ray cluster")
    parser.add_argument("--out", required=True, help="results, tables, plots, mission reports")
    parser.add_argument("--config", default=None, help="rover YAML for the VL-Explore missions")
    parser.add_argument(
        "--target", default=None, help='what VL-Explore looks for (default "a brown teddy bear")'
    )
    parser.add_argument(
        "--perception",
        choices=["clip", "oracle", "auto"],
        default="auto",
        help="VL-Explore's perception (default auto: CLIP where weights exist, else the oracle)",
    )
    parser.add_argument(
        "--timeout",
        type=float,
        default=None,
        help="wall seconds per VL-Explore mission (default limits.time_limit_s)",
    )
    parser.add_argument(
        "--rtf", type=float, default=None, help="simulation real-time factor (default the config's)"
    )
    parser.add_argument(
        "--lockstep",
        action="store_true",
        help="VL-Explore missions in lockstep (in-process devices, one thread, repeatable; "
        "sim.mode lockstep)",
    )
    parser.set_defaults(func=_eval)


def _fail(message: str) -> int:
    print(f"error: {message}", file=sys.stderr)
    return 2


def _eval(args: argparse.Namespace) -> int:
    from rover_fw.config import ConfigError, RoverConfig, load_config
    from rover_fw.eval.firmware_trial import DEFAULT_TARGET, FirmwareSettings
    from rover_fw.eval.grid import Manifest, PointError, load_grid, load_manifest
    from rover_fw.eval.methods import BaselineSettings, TrialRunner, build_specs, method_names
    from rover_fw.eval.plots import write_plots
    from rover_fw.eval.sweep import RESULTS_FILE, SHOWN_ERRORS, run_sweep
    from rover_fw.eval.tables import evaluate, write_tables
    from sim_hal.world.occupancy import MapError, load_map
    from sim_hal.world.places import FreeSpace, load_places, places_file, with_default_places
    from sim_hal.world.world import PLACEMENT_MARGIN_M

    known = method_names()
    methods = args.methods or known
    unknown = [m for m in methods if m not in known]
    if unknown:
        return _fail(f"unknown method {', '.join(map(repr, unknown))}; known: {', '.join(known)}")
    if min(args.seeds, args.baseline_seeds, args.workers or 1) < 1:
        return _fail("--seeds, --baseline-seeds and --workers must be at least 1")
    if (args.timeout is not None and args.timeout <= 0) or (args.rtf is not None and args.rtf < 0):
        return _fail("--timeout must be positive and --rtf at least 0")
    if args.ray is not None:
        try:
            import ray  # noqa: F401 - only to say early that the extra is missing
        except ImportError:
            return _fail("--ray needs Ray: pip install 'rover-fw[eval]'")
    map_path = Path(args.map).resolve()
    if not map_path.is_file():
        return _fail(f"--map {args.map}: no such file")
    try:
        config = load_config(args.config) if args.config else RoverConfig()
    except (ConfigError, OSError) as exc:
        return _fail(str(exc))
    if args.lockstep:
        config = config.model_copy(
            update={"sim": config.sim.model_copy(update={"mode": "lockstep"})}
        )
    try:
        grid = load_grid(map_path, config.geometry.robot_radius_m)
        if args.pairs is not None:
            manifest = load_manifest(args.pairs)
        else:
            named = load_places(map_path)
            if len(named) < 2:  # a map that names none gets start and target, as in rover-fw sim
                occupancy = load_map(map_path)
                free = FreeSpace(occupancy, occupancy.blocked(config.sim.unknown_cells))
                clearance = config.geometry.robot_radius_m + PLACEMENT_MARGIN_M
                named = with_default_places(free, named, clearance)
                print(
                    f"note: {places_file(map_path)} names fewer than two places; using "
                    + ", ".join(f"{n} ({p.x:.2f}, {p.y:.2f})" for n, p in named.items()),
                    file=sys.stderr,
                )
            places = {name: (p.x, p.y) for name, p in named.items()}
            manifest = Manifest(places, places)
        for name, xy in manifest.points():
            grid.require_free(name, xy)
    except (MapError, PointError, OSError) as exc:
        return _fail(str(exc))
    try:
        pairs = manifest.pairs() if args.only is None else manifest.select(args.only)
    except ValueError as exc:
        return _fail(f"--only: {exc}")
    if not pairs:
        return _fail(f"{args.pairs}: no source/target pair with different names")

    out = Path(args.out).resolve()
    baselines = BaselineSettings()
    runner = TrialRunner(
        map_path=str(map_path),
        radius_m=config.geometry.robot_radius_m,
        firmware=FirmwareSettings(
            map_path=str(map_path),
            out_dir=str(out),
            config=config,
            target_text=args.target or DEFAULT_TARGET,
            perception=args.perception,
            timeout_s=args.timeout,
            real_time_factor=args.rtf,
        ),
        baselines=baselines,
    )
    specs = build_specs(
        methods, pairs, seeds=args.seeds, baseline_seeds=args.baseline_seeds, settings=baselines
    )
    began = time.monotonic()
    outcome = run_sweep(
        specs, runner, out, workers=args.workers or os.cpu_count() or 1, ray_address=args.ray
    )
    elapsed = time.monotonic() - began
    ev = evaluate(outcome.results, grid, pairs, methods, baselines)
    written = [*write_tables(ev, out), *write_plots(ev, grid, out / "figures")]
    print(
        f"{len(outcome.results)}/{len(specs)} trials ({outcome.ran} run now in {elapsed:.1f} s, "
        f"{outcome.resumed} from {out / RESULTS_FILE})"
    )
    for path in written:
        print(f"wrote {path}")
    if outcome.errors:
        for spec, why in outcome.errors[:SHOWN_ERRORS]:
            print(f"error: trial {spec.key}: {why}", file=sys.stderr)
        print(
            f"{len(outcome.errors)} trial(s) raised and were not recorded; "
            "run the same command again to retry them",
            file=sys.stderr,
        )
        return 1
    return 0
