"""``rover-fw bench``: the paper's performance table, or benchmark suites and their medians.

Without a suite it measures the pipeline table (``bench_table.py``). A suite is a file
``tests/bench/test_*.py`` of the source tree (pytest-benchmark tests), named
``test_bench_<suite>.py`` or ``test_<suite>_bench.py``; a part adds its suite by adding
such a file, nothing here changes; ``all`` runs every suite. Benchmarks never assert on
time: they measure, this prints.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

BENCH_DIR = Path(__file__).resolve().parents[2] / "tests" / "bench"


def suite_name(path: Path | str) -> str:
    """``test_bench_perception.py`` and ``test_sim_bench.py`` -> ``perception``, ``sim``."""
    stem = Path(path).stem.removeprefix("test_")
    return stem.removeprefix("bench_").removesuffix("_bench")


def suites(bench_dir: Path = BENCH_DIR) -> dict[str, Path]:
    """Suite name -> file, for every ``tests/bench/test_*.py``."""
    return {suite_name(p): p for p in sorted(bench_dir.glob("test_*.py"))}


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "bench", help="the paper's performance table here, or benchmark suites' medians"
    )
    parser.add_argument(
        "suite", nargs="*", help="suites to run, or all (default: the performance table); --list"
    )
    parser.add_argument("--list", action="store_true", help="list the suites and exit")
    parser.add_argument("-k", dest="keyword", help="only benchmarks matching this pytest -k")
    parser.add_argument("--json", help="also keep pytest-benchmark's JSON here")
    parser.add_argument("--markdown", help="also write the suites' table to this Markdown file")
    _table_arguments(parser)
    parser.set_defaults(func=_bench)


def _table_arguments(parser: argparse.ArgumentParser) -> None:
    table = parser.add_argument_group("the performance table (rover-fw bench without a suite)")
    table.add_argument("--frames", type=int, default=30, help="decisions measured per row")
    table.add_argument(
        "--repeat", type=int, default=1, help="alternate the modes in this many runs per row"
    )
    table.add_argument("--out", default="out/bench", help="folder for perf.md and perf.json")
    table.add_argument("--config", help="rover YAML (pipeline threads, grid, control rate)")
    table.add_argument("--model", default="ViT-B-32", help="open_clip model (random weights)")
    table.add_argument("--weights", help="an export directory instead of random weights")
    table.add_argument("--checkpoint", help="the torch checkpoint of --weights, for the torch row")
    table.add_argument(
        "--work", default="~/.cache/rover-fw/bench", help="where random weights are built"
    )
    table.add_argument(
        "--encoders", help="only these candidate labels' backends, e.g. onnx,openvino"
    )
    table.add_argument(
        "--mission-s", type=float, default=30.0, help="rover-fw sim run for RSS (0: skip)"
    )


def median_table(report: dict[str, Any], load: tuple[float, float, float] | None = None) -> str:
    """Markdown table (suite, benchmark, median, IQR, rounds) from pytest-benchmark JSON."""
    rows = ["| suite | benchmark | median (ms) | IQR (ms) | rounds |", "|---|---|---:|---:|---:|"]
    for bench in report.get("benchmarks", []):
        stats = bench["stats"]
        suite = suite_name(bench["fullname"].split("::")[0])
        rows.append(
            f"| {suite} | {bench['name']} | {stats['median'] * 1e3:.2f} | "
            f"{stats['iqr'] * 1e3:.2f} | {stats['rounds']} |"
        )
    machine = report.get("machine_info", {})
    cpu = machine.get("cpu", {}).get("brand_raw", "unknown CPU")
    rows.append("")
    cores = machine.get("cpu", {}).get("count", "?")
    line = f"Machine: {cpu}, {cores} cores; python {machine.get('python_version', '?')}"
    if load is not None:
        line += (
            f"; load average at start {load[0]:.2f} / {load[1]:.2f} / {load[2]:.2f} (1/5/15 min)"
        )
    rows.append(line + ".")
    return "\n".join(rows) + "\n"


def _bench(args: argparse.Namespace) -> int:
    found = suites()
    if not found:
        print(
            f"error: no benchmark suites under {BENCH_DIR} (run from a source checkout)",
            file=sys.stderr,
        )
        return 2
    if args.list:
        for name, path in found.items():
            print(f"{name:<20} {path}")
        return 0
    if not args.suite:
        from rover_fw.cli.bench_table import run

        return run(args)
    if args.suite == ["all"]:
        args.suite = list(found)
    unknown = [s for s in args.suite if s not in found]
    if unknown:
        print(
            f"error: unknown suite(s) {', '.join(unknown)}; known: {', '.join(found)}",
            file=sys.stderr,
        )
        return 2
    files = [str(found[s]) for s in args.suite]
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(args.json) if args.json else Path(tmp) / "bench.json"
        cmd = [
            sys.executable,
            "-m",
            "pytest",
            *files,
            "-q",
            "--benchmark-only",
            "--benchmark-enable",
            f"--benchmark-json={out}",
            "-p",
            "no:cacheprovider",
        ]
        if args.keyword:
            cmd += ["-k", args.keyword]
        load = os.getloadavg()  # other work on the machine inflates the medians: say so
        rc = subprocess.run(cmd, check=False).returncode
        if not out.is_file():
            print(f"error: the benchmarks produced no report (pytest exit {rc})", file=sys.stderr)
            return rc or 1
        table = median_table(json.loads(out.read_text(encoding="utf-8")), load)
    print(table, end="")
    if args.markdown:
        Path(args.markdown).write_text(table, encoding="utf-8")
    return rc
