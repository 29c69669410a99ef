"""Soak: simulated missions back to back with random faults, watching the process for leaks.

``python -m tests.measure.soak [--minutes 30] [--out out/soak] [--seed 0] [--rtf 0.5]``
(``make soak``, ``SOAK_MINUTES``) runs whole missions in this one process, as the
fault matrix does (``support.fault_mission``: the real firmware against the simulated
rover on the bundled map), each with one fault of the matrix drawn at random and
injected at a random moment, until the time is up. Every second it samples the
process: resident memory, threads, open file descriptors and the running mission's
recorder queue. Every run is judged as in the matrix and its recording opened and
compared with what was handed to the recorder, then deleted (``--keep`` keeps them).
Writes ``summary.md`` and ``soak.png`` to ``--out``; nothing is asserted, the exit
status is 1 when a run failed a check or a recording did not open.
"""

from __future__ import annotations

import argparse
import os
import random
import shutil
import statistics
import threading
import time
from collections import Counter, defaultdict
from dataclasses import dataclass, field
from pathlib import Path

from matplotlib.figure import Figure

from tests.support.fault_matrix import FAULTS, judge, recording_losses
from tests.support.fault_mission import (
    FaultUnavailableError,
    MissionUnderFault,
    mission_config,
    run_mission,
)

METRICS = (("rss_mib", "RSS (MiB)"), ("threads", "threads"), ("fds", "open fds"))
METRICS += (("queue", "recorder queue"),)


@dataclass
class Sampler:
    """Samples this process once a second on its own thread."""

    every_s: float = 1.0
    t0: float = 0.0
    rows: list[dict[str, float]] = field(default_factory=list)
    mission: MissionUnderFault | None = None  # the running one, for its recorder queue
    index: int = 0
    _stop: threading.Event = field(default_factory=threading.Event)

    def start(self) -> None:
        self.t0 = time.monotonic()
        self._thread = threading.Thread(target=self._run, name="soak-sampler", daemon=True)
        self._thread.start()

    def minute(self) -> float:
        return (time.monotonic() - self.t0) / 60.0

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(5.0)

    def _run(self) -> None:
        while not self._stop.wait(self.every_s):
            status = dict(
                line.split(":", 1) for line in Path("/proc/self/status").read_text().splitlines()
            )
            mission = self.mission
            # the queue has no public depth: qsize() of the recorder's own queue
            queue = mission.recorder._queue.qsize() if mission is not None else 0
            self.rows.append(
                {
                    "minute": self.minute(),
                    "rss_mib": int(status["VmRSS"].split()[0]) / 1024.0,
                    "threads": int(status["Threads"]),
                    "fds": len(os.listdir("/proc/self/fd")),
                    "queue": queue,
                    "mission": self.index,
                    "running": mission is not None,
                }
            )


@dataclass
class Tally:
    """Outcomes per fault, and every failure's text."""

    runs: Counter[str] = field(default_factory=Counter)
    passed: Counter[str] = field(default_factory=Counter)
    not_injected: Counter[str] = field(default_factory=Counter)
    failures: list[str] = field(default_factory=list)
    recordings: int = 0
    recordings_open: int = 0
    items: int = 0
    missing: int = 0
    starts: list[float] = field(default_factory=list)  # minute each mission started


def soak(args: argparse.Namespace) -> tuple[Sampler, Tally]:
    rng = random.Random(args.seed)
    sampler, tally = Sampler(), Tally()
    sampler.start()
    deadline = time.monotonic() + args.minutes * 60.0
    n = 0
    while time.monotonic() < deadline:
        n += 1
        fault = rng.choice(FAULTS)
        inject_at = rng.uniform(2.0, 10.0)
        folder = args.out / "missions" / f"{n:04d}"
        config = mission_config(rtf=args.rtf, seed=rng.randrange(1000))
        sampler.index = n
        tally.starts.append(sampler.minute())

        def started(mission: MissionUnderFault) -> None:
            sampler.mission = mission

        try:
            run = run_mission(
                fault,
                folder,
                config,
                inject_at=inject_at,
                to_the_end_s=inject_at + fault.duration_s + 20.0,
                on_start=started,
            )
        except FaultUnavailableError as exc:
            print(f"{n:4d} {fault.name}: skipped ({exc})", flush=True)
            continue
        finally:
            sampler.mission = None
        tally.runs[fault.name] += 1
        if run.inject_at is None:
            tally.not_injected[fault.name] += 1
            verdict_text = f"ended ({run.state}) before the fault"
        else:
            verdict = judge(run, fault)
            tally.passed[fault.name] += verdict.passed
            if not verdict.passed:
                tally.failures.append(f"mission {n}, {fault.name}: {'; '.join(verdict.problems)}")
            verdict_text = "pass" if verdict.passed else "FAIL"
        tally.recordings += 1
        if run.recording is not None:
            total, missing, errors = recording_losses(run, run.ended_at)
            expected_cut = fault.needs_disk and run.inject_at is not None
            opened = total > 0 and (expected_cut or not errors)
            tally.recordings_open += opened
            if not expected_cut:
                tally.items += total
                tally.missing += missing
            if not opened:
                tally.failures.append(f"mission {n}: recording did not read back: {errors[:2]}")
        print(
            f"{n:4d} {fault.name} at {inject_at:.1f} s: {verdict_text}; {run.state} "
            f"at {run.ended_at - run.started:.1f} s",
            flush=True,
        )
        if not args.keep:
            shutil.rmtree(folder, ignore_errors=True)
    sampler.stop()
    return sampler, tally


@dataclass(frozen=True)
class Trend:
    """One metric over the soak: per-mission peaks and the level between missions."""

    peaks: list[float]  # the highest sample of each mission, in order
    idle: list[float]  # the lowest sample between two missions, in order

    def growth(self) -> float:
        """Change per mission of the peaks over the second half of the missions."""
        half = self.peaks[len(self.peaks) // 2 :]
        if len(half) < 2:
            return 0.0
        return statistics.linear_regression(range(len(half)), half).slope


def trend(rows: list[dict[str, float]], key: str) -> Trend:
    peaks: dict[float, float] = {}
    idle: dict[float, float] = {}
    for r in rows:
        into = peaks if r["running"] else idle
        into[r["mission"]] = (max if r["running"] else min)(into.get(r["mission"], r[key]), r[key])
    return Trend([peaks[k] for k in sorted(peaks)], [idle[k] for k in sorted(idle)])


def plot(rows: list[dict[str, float]], starts: list[float], path: Path) -> None:
    fig = Figure(figsize=(8, 8))
    axes = fig.subplots(len(METRICS), 1, sharex=True)
    minutes = [r["minute"] for r in rows]
    for ax, (key, label) in zip(axes, METRICS, strict=True):
        ax.plot(minutes, [r[key] for r in rows], lw=1)
        for s in starts:
            ax.axvline(s, color="0.85", lw=0.5, zorder=0)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("minutes (grey: a mission starts)")
    fig.suptitle("soak: simulated missions back to back, one random fault each")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def summary(args: argparse.Namespace, sampler: Sampler, tally: Tally, minutes: float) -> str:
    lines = [
        f"`python -m tests.measure.soak --minutes {args.minutes:g} --rtf {args.rtf:g} "
        f"--seed {args.seed}`: {sum(tally.runs.values())} missions in {minutes:.1f} min "
        f"(simulated time at {args.rtf:g}x real time), one random fault each.",
        "",
        "| measured | peak, missions 1 / 2 / last | max | peak change per mission, second "
        "half | between missions, first / last |",
        "|---|---:|---:|---:|---:|",
    ]
    for key, label in METRICS:
        t = trend(sampler.rows, key)
        firsts = " / ".join(f"{v:.0f}" for v in [*t.peaks[:2], t.peaks[-1]])
        between = f"{t.idle[0]:.0f} / {t.idle[-1]:.0f}" if t.idle else "-"
        lines.append(f"| {label} | {firsts} | {max(t.peaks):.0f} | {t.growth():+.1f} | {between} |")
    lines += [
        "",
        f"Recordings: {tally.recordings_open} of {tally.recordings} opened and read back; "
        f"{tally.items - tally.missing} of {tally.items} items handed to the recorder are in "
        "them (disk-full runs aside: their files end where the disk filled).",
        "",
        "| fault | runs | passed every check | ended before the fault was due |",
        "|---|---:|---:|---:|",
    ]
    lines += [
        f"| {f.name} | {tally.runs[f.name]} | {tally.passed[f.name]} | "
        f"{tally.not_injected[f.name]} |"
        for f in FAULTS
        if tally.runs[f.name]
    ]
    if tally.failures:
        grouped: defaultdict[str, int] = defaultdict(int)
        for text in tally.failures:
            grouped[text.split(": ", 1)[-1]] += 1
        lines += ["", "Failures:", ""] + [f"- {text} ({k}x)" for text, k in grouped.items()]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=30.0)
    parser.add_argument("--out", type=Path, default=Path("out/soak"))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--rtf", type=float, default=0.5, help="simulated seconds per second")
    parser.add_argument("--keep", action="store_true", help="keep every mission's folder")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    began = time.monotonic()
    sampler, tally = soak(args)
    text = summary(args, sampler, tally, (time.monotonic() - began) / 60.0)
    (args.out / "summary.md").write_text(text)
    plot(sampler.rows, tally.starts, args.out / "soak.png")
    print(text)
    return 1 if tally.failures else 0


if __name__ == "__main__":
    raise SystemExit(main())
