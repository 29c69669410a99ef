"""The sweep: every (method, pair, seed) trial, run locally or on a Ray cluster, resumable.

Each finished trial is appended to ``results.jsonl`` as it comes back (the trials that
finish together share one flush and fsync), so an interrupted sweep loses at most the
trials in flight; the next run reads the file,
skips the keys already there and runs the rest. A malformed line (a line cut by a
crash, a hand edit) is reported with its file and line and skipped. Results come back
in the order of the specs, never in completion order, so the same specs give the same
tables from a process pool, from Ray, or one by one.

A trial that raises is not a result (a failure is a result; a crash is a bug or a
missing resource): it is reported and left out of the file, so the next run retries it.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import sys
from collections.abc import Callable, Generator, Iterable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from contextlib import closing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from rover_fw.eval.trial import TrialResult, TrialSpec

log = logging.getLogger(__name__)

RESULTS_FILE = "results.jsonl"
SHOWN_ERRORS = 10  # trials that raised, logged one by one; the rest are only counted
Runner = Callable[[TrialSpec], TrialResult]  # picklable: a module-level function or object
Finished = list[tuple[TrialSpec, TrialResult | BaseException]]  # trials done at once


@dataclass
class SweepOutcome:
    """What a sweep produced: ``results`` in spec order, what it ran, what went wrong."""

    results: list[TrialResult]
    ran: int = 0  # trials run by this call
    resumed: int = 0  # trials found in the results file and not run again
    errors: list[tuple[TrialSpec, str]] = field(default_factory=list)  # raised, not recorded
    malformed: list[str] = field(default_factory=list)  # "file:line: why"


def read_results(path: Path) -> tuple[dict[str, TrialResult], list[str]]:
    """Results by spec key (a later line for a key replaces an earlier one) and the
    malformed lines as ``"file:line: why"``; a missing file is no results."""
    results: dict[str, TrialResult] = {}
    problems: list[str] = []
    if not path.is_file():
        return results, problems
    with path.open(encoding="utf-8", errors="replace") as f:
        for number, line in enumerate(f, start=1):
            if not line.strip():
                continue
            try:
                result = TrialResult.from_json(line)
            except (ValueError, KeyError, TypeError, AttributeError) as exc:
                problems.append(f"{path}:{number}: malformed result skipped ({exc})")
                continue
            results[result.spec.key] = result
    return results, problems


class ResultsFile:
    """Appends one JSON line per result, durable before the next trial is counted."""

    def __init__(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        cut = path.is_file() and path.stat().st_size > 0 and not _ends_with_newline(path)
        self._file = path.open("a", encoding="utf-8")
        if cut:  # a line cut by a crash stays malformed but does not swallow the next one
            self._file.write("\n")

    def append(self, results: list[TrialResult]) -> None:
        """One line each, then one fsync (4 ms here: per line it outweighed cheap trials)."""
        self._file.write("".join(r.to_json() + "\n" for r in results))
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self) -> None:
        self._file.close()


def _ends_with_newline(path: Path) -> bool:
    with path.open("rb") as f:
        f.seek(-1, os.SEEK_END)
        return f.read(1) == b"\n"


def unique(specs: Iterable[TrialSpec]) -> list[TrialSpec]:
    """The specs in order, each key once (its first spec)."""
    seen: dict[str, TrialSpec] = {}
    for spec in specs:
        seen.setdefault(spec.key, spec)
    return list(seen.values())


def run_sweep(
    specs: Iterable[TrialSpec],
    runner: Runner,
    out_dir: Path,
    *,
    workers: int | None = None,
    ray_address: str | None = None,
    progress: bool = True,
) -> SweepOutcome:
    """Run the specs not yet in ``out_dir/results.jsonl`` and return all of their results.

    ``workers`` processes (default: the CPU count; 1 runs in this process), or the
    tasks of the Ray cluster at ``ray_address``. The log of worker processes goes to
    ``out_dir/logs/`` so it does not tear the progress bar.
    """
    wanted = unique(specs)
    path = out_dir / RESULTS_FILE
    known, malformed = read_results(path)
    for problem in malformed:
        log.warning("%s", problem)
    todo = [spec for spec in wanted if spec.key not in known]
    outcome = SweepOutcome([], resumed=len(wanted) - len(todo), malformed=malformed)
    log_dir = out_dir / "logs"
    if ray_address is not None:
        finished = _on_ray(todo, runner, ray_address, log_dir)
    elif (workers or os.cpu_count() or 1) > 1 and len(todo) > 1:
        finished = _on_pool(todo, runner, workers or os.cpu_count() or 1, log_dir)
    else:
        finished = ([(spec, _attempt(runner, spec))] for spec in todo)
    out = ResultsFile(path)
    try:
        with closing(finished), _Progress(progress, len(wanted), outcome.resumed) as advance:
            for batch in finished:
                done = [(spec, r) for spec, r in batch if isinstance(r, TrialResult)]
                out.append([r for _, r in done])
                known.update((spec.key, r) for spec, r in done)
                outcome.ran += len(done)
                for spec, exc in batch:
                    if not isinstance(exc, TrialResult):
                        _raised(outcome, spec, exc)
                advance(len(batch))
    finally:
        out.close()
    outcome.results = [known[spec.key] for spec in wanted if spec.key in known]
    return outcome


def _raised(outcome: SweepOutcome, spec: TrialSpec, exc: BaseException) -> None:
    why = f"{type(exc).__name__}: {exc}"
    if len(outcome.errors) < SHOWN_ERRORS:  # a broken pool fails every trial left
        log.error("trial %s raised (not recorded, rerun to retry): %s", spec.key, why)
    outcome.errors.append((spec, why))


def _attempt(runner: Runner, spec: TrialSpec) -> TrialResult | Exception:
    try:
        return runner(spec)
    except Exception as exc:
        return exc


class _Progress:
    """A rich progress bar with ETA over the whole sweep (resumed trials count as done)."""

    def __init__(self, enabled: bool, total: int, done: int) -> None:
        self._bar = Progress(
            TextColumn("[bold]sweep"),
            BarColumn(),
            MofNCompleteColumn(),
            TimeElapsedColumn(),
            TextColumn("eta"),
            TimeRemainingColumn(),
            console=Console(stderr=True),
            disable=not enabled,
        )
        self._task = self._bar.add_task("sweep", total=total, completed=done)

    def __enter__(self) -> Callable[[int], None]:
        self._bar.start()
        return lambda n: self._bar.advance(self._task, n)

    def __exit__(self, *exc: object) -> None:
        self._bar.stop()


# --- executors: each yields batches of (spec, result or exception) as trials finish ---------


def _worker_setup(log_dir: str) -> None:
    """Send a worker process's log and its stdout/stderr (a mission's progress line, the
    renderer's banner) to its own file, once per process, so they do not tear the sweep's
    progress bar."""
    root = logging.getLogger()
    if getattr(root, "_rover_sweep_worker", False):
        return
    Path(log_dir).mkdir(parents=True, exist_ok=True)
    stream = (Path(log_dir) / f"worker-{os.getpid()}.log").open("a", buffering=1)
    for fd in (1, 2):  # C code writes there too (PyBullet's EGL banner)
        os.dup2(stream.fileno(), fd)
    sys.stdout = sys.stderr = stream
    handler = logging.StreamHandler(stream)
    handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)-7s %(name)s: %(message)s"))
    root.handlers[:] = [handler]
    root.setLevel(logging.INFO)
    root._rover_sweep_worker = True  # type: ignore[attr-defined]


def _in_worker(runner: Runner, spec: TrialSpec, log_dir: str) -> TrialResult:
    _worker_setup(log_dir)
    return runner(spec)


_pool_runner: Runner | None = None  # a pool worker's runner, received once at its start


def _pool_worker_start(runner: Runner, log_dir: str) -> None:
    global _pool_runner  # noqa: PLW0603 - per worker process, set once before any trial
    _pool_runner = runner
    _worker_setup(log_dir)


def _in_pool_worker(spec: TrialSpec) -> TrialResult:
    assert _pool_runner is not None, "the pool's initializer sets the runner"
    return _pool_runner(spec)


def _on_pool(
    specs: list[TrialSpec], runner: Runner, workers: int, log_dir: Path
) -> Generator[Finished]:
    """A local process pool; spawned, not forked: the parent runs threads (the progress
    bar) and a forked PyBullet/EGL or CAN state is not safe to inherit."""
    pool = ProcessPoolExecutor(
        max_workers=min(workers, len(specs)),
        mp_context=multiprocessing.get_context("spawn"),
        initializer=_pool_worker_start,
        initargs=(runner, str(log_dir)),  # once per worker, not pickled with every trial
    )
    finished = False
    try:
        pending = {pool.submit(_in_pool_worker, spec): spec for spec in specs}
        while pending:  # each pass takes at least one finished trial off
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            yield [(pending.pop(f), f.exception() or f.result()) for f in done]
        finished = True
    finally:  # interrupted: drop the queued trials instead of running them all first
        pool.shutdown(wait=finished, cancel_futures=not finished)


def _on_ray(
    specs: list[TrialSpec], runner: Runner, address: str, log_dir: Path
) -> Generator[Finished]:
    """The same trials as Ray tasks (one CPU each) on the cluster at ``address``.

    The workers import ``rover_fw`` from their own environment; the map, the output
    folder and the log folder must be absolute paths that exist on every node.
    """
    import ray  # noqa: PLC0415 - optional: the `eval` extra (the CLI checks it)

    ray.init(address=address, log_to_driver=False, logging_level=logging.WARNING)
    try:
        task = ray.remote(num_cpus=1)(_in_worker)
        shared = ray.put(runner)
        pending: dict[Any, TrialSpec] = {
            task.remote(shared, spec, str(log_dir.resolve())): spec for spec in specs
        }
        while pending:  # each pass takes at least one finished task off
            refs = list(pending)
            ray.wait(refs, num_returns=1)  # block until one is done ...
            done, _ = ray.wait(refs, num_returns=len(refs), timeout=0)  # ... take all done by now
            yield [(pending.pop(ref), _ray_get(ray, ref)) for ref in done]
    finally:
        ray.shutdown()


def _ray_get(ray: Any, ref: Any) -> TrialResult | BaseException:
    try:
        return ray.get(ref)
    except ray.exceptions.RayError as exc:
        return exc
