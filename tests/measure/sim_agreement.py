"""Do the simulation's modes give the same missions? Wire-level at RTF 1, above 1, lockstep.

``python -m tests.measure.sim_agreement --map MAP --pairs SRC:DST ... --seeds N
[--modes wire@1 wire@2 lockstep] [--out DIR]`` runs each pair and seed once per mode
(oracle perception, the default config otherwise) and writes ``agreement.md`` and
``agreement.json``: per mission the outcome, path length, simulated and wall time,
then per mode against the first one the share of equal outcomes and the path-length
difference of missions both finished. Lockstep runs twice, so its repeatability is in
the table too. Outcomes, not timings, are the point: a loaded host makes the wire-level
mode lag (its drivers' threads race the world in wall time), lockstep never does.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import time
from pathlib import Path

from rover_fw.config.schema import RoverConfig
from rover_fw.eval.firmware_trial import DEFAULT_TARGET, pair_slug
from rover_fw.eval.sim_mission import run_sim_mission


def mode_config(mode: str, seed: int) -> RoverConfig:
    """``wire@R`` (real drivers, real-time factor R) or ``lockstep``."""
    sim: dict = {"seed": seed}
    if mode == "lockstep":
        sim["mode"] = "lockstep"
    else:
        name, _, rtf = mode.partition("@")
        if name != "wire" or not rtf:
            raise SystemExit(f"mode {mode!r}: expected wire@RTF or lockstep")
        sim.update(mode="wire", real_time_factor=float(rtf))
    return RoverConfig.model_validate(
        {"sim": sim, "pipeline": {"perception": "oracle"}, "live_view": {"enabled": False}}
    )


def run_one(map_path: str, pair: tuple[str, str], seed: int, mode: str, out: Path) -> dict:
    config = mode_config(mode, seed)
    began = time.monotonic()
    summary = run_sim_mission(
        config,
        map_path,
        target=DEFAULT_TARGET,
        out_dir=out,
        timeout_s=3 * config.limits.time_limit_s,
        start=pair[0],
        target_at=pair[1],
    ).summary
    return {
        "pair": f"{pair[0]}->{pair[1]}",
        "seed": seed,
        "mode": mode,
        "outcome": summary.outcome,
        "path_m": round(summary.path_length_m, 3),
        "sim_s": round(summary.duration_s, 2),
        "wall_s": round(time.monotonic() - began, 1),
        "contacts": summary.contacts,
    }


def compare(rows: list[dict], reference: str, mode: str) -> str:
    """One line: equal outcomes and path differences of ``mode`` against ``reference``."""
    ref = {(r["pair"], r["seed"]): r for r in rows if r["mode"] == reference}
    other = [r for r in rows if r["mode"] == mode]
    same = [r for r in other if ref[(r["pair"], r["seed"])]["outcome"] == r["outcome"]]
    diffs = [
        abs(r["path_m"] - ref[(r["pair"], r["seed"])]["path_m"])
        for r in other
        if r["outcome"] == "done" and ref[(r["pair"], r["seed"])]["outcome"] == "done"
    ]
    median = f"{statistics.median(diffs):.2f}" if diffs else "n/a"
    worst = f"{max(diffs):.2f}" if diffs else "n/a"
    return (
        f"| {mode} vs {reference} | {len(same)}/{len(other)} | {len(diffs)} | {median} | {worst} |"
    )


def write(rows: list[dict], modes: list[str], out: Path) -> Path:
    lines = [
        "| pair | seed | mode | outcome | path (m) | sim (s) | wall (s) | contacts |",
        "|---|---|---|---|---|---|---|---|",
    ]
    lines += [
        f"| {r['pair']} | {r['seed']} | {r['mode']} | {r['outcome']} | {r['path_m']:.2f} | "
        f"{r['sim_s']:.1f} | {r['wall_s']:.1f} | {r['contacts']} |"
        for r in rows
    ]
    lines += [
        "",
        "| comparison | same outcome | both done | median path diff (m) | largest (m) |",
        "|---|---|---|---|---|",
    ]
    lines += [compare(rows, modes[0], m) for m in modes[1:]]
    path = out / "agreement.md"
    path.write_text("\n".join(lines) + "\n")
    (out / "agreement.json").write_text(json.dumps(rows, indent=1))
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--map", required=True)
    parser.add_argument("--pairs", nargs="+", required=True, metavar="SRC:DST")
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--modes", nargs="+", default=["wire@1", "wire@2", "lockstep"])
    parser.add_argument("--out", default="out/sim_agreement")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    pairs = [tuple(p.split(":", 1)) for p in args.pairs]
    if any(len(p) != 2 for p in pairs):
        raise SystemExit("--pairs: each is SRC:DST (place names)")
    modes = list(args.modes)
    if "lockstep" in modes:
        modes.append("lockstep (again)")
    rows: list[dict] = []
    for pair in pairs:
        for seed in range(args.seeds):
            for mode in modes:
                run_mode = mode.removesuffix(" (again)")
                folder = out / "missions" / mode.replace(" ", "_") / pair_slug(*pair) / f"{seed}"
                row = run_one(args.map, pair, seed, run_mode, folder)
                row["mode"] = mode
                rows.append(row)
                print(json.dumps(row), flush=True)
                write(rows, modes, out)
    print(write(rows, modes, out).read_text())
    if not all(math.isfinite(r["path_m"]) for r in rows):
        raise SystemExit("a mission has no path length")


if __name__ == "__main__":
    main()
