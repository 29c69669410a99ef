"""Kill ``rover-fw sim`` missions with SIGKILL at random moments and judge what is left.

``python -m tests.measure.crash_safety [--missions 20] [--first 0] [--seed 0]
[--max-kill-s 12] [--no-restart] [--out DIR]`` runs each mission as a child process
(the bundled warehouse map, oracle perception) and kills it a random time, uniform in
``0..max-kill-s`` s, after its recording appeared; then starts the firmware again,
lets it run until its recording shows it driving, and kills that one too. The rules
are ``tests/support/crash.py``'s: each killed recording opens, holds everything up to
about the last second before the kill and is damaged only at its cut; the restarted
firmware sends no non-zero wheel command while any check holds. ``--first N`` reruns
from mission N with the same kill moments. Prints a Markdown table and the
counts (docs/reliability.md, "Crash safety"). A measurement: nothing is asserted.
"""

from __future__ import annotations

import argparse
import random
import statistics
import tempfile
from pathlib import Path

from rover_fw.cli.bench_table import BUNDLED_MAP
from tests.support.crash import LOSS_BOUND_S, crash, judge_crash, restart_after


def _ms(seconds: float | None) -> str:
    return "-" if seconds is None else f"{seconds * 1000:.0f}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--missions", type=int, default=20)
    parser.add_argument("--first", type=int, default=0, help="rerun from this mission on")
    parser.add_argument("--seed", type=int, default=0, help="the kill moments' random seed")
    parser.add_argument("--max-kill-s", type=float, default=12.0)
    parser.add_argument("--no-restart", action="store_true", help="skip the restarts")
    parser.add_argument("--out", type=Path, default=None, help="folder (default: a temp one)")
    args = parser.parse_args(argv)
    rng = random.Random(args.seed)
    root = args.out or Path(tempfile.mkdtemp(prefix="crash-safety-"))
    print(f"missions in {root}; loss bound {LOSS_BOUND_S} s\n")
    print(
        "| # | kill after s | killed | records | last write before kill ms | unread bytes | "
        "newest record before last write ms | largest gap ms | restart drove after s | "
        "start-up holds | problems |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    losses: list[float] = []
    failed = restarts_failed = ended = 0
    for i in range(args.first + args.missions):
        moment = rng.uniform(0, args.max_kill_s)  # drawn for every index: reruns repeat it
        if i < args.first:
            continue
        run = crash(root / f"m{i:02d}", BUNDLED_MAP, seed=i, kill_after_s=moment)
        verdict = judge_crash(run)
        start = (
            None if args.no_restart else restart_after(root / f"m{i:02d}-restart", BUNDLED_MAP, i)
        )
        ended += run.killed_ns is None
        failed += bool(verdict.problems)
        restarts_failed += bool(start is not None and start.problems)
        if verdict.since_write_s is not None:
            losses.append(verdict.since_write_s)
        problems = verdict.problems + ([] if start is None else start.problems)
        killed = "yes" if run.killed_ns else f"exited {run.exit_code}"
        print(
            f"| {i} | {run.kill_after_s:.1f} | {killed} | "
            f"{verdict.records} | {_ms(verdict.since_write_s)} | {verdict.unread_bytes} | "
            f"{_ms(verdict.lag_s)} | {_ms(verdict.max_gap_s)} | "
            f"{'-' if start is None or start.drove_at_s is None else f'{start.drove_at_s:.2f}'} | "
            f"{'-' if start is None else ', '.join(start.startup_holds)} | "
            f"{'; '.join(problems) or 'none'} |",
            flush=True,
        )
    print(
        f"\n{args.missions} missions, {args.missions - ended} killed ({ended} exited first); "
        f"recordings failing a rule: {failed}; restarts failing: "
        f"{'not run' if args.no_restart else restarts_failed}"
    )
    if losses:
        print(
            f"last write before the kill: median {statistics.median(losses) * 1000:.0f} ms, "
            f"max {max(losses) * 1000:.0f} ms"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
