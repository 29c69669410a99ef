"""The sweep resumes where it stopped, survives a damaged results file, and gives the same
results whatever runs the trials (one by one, a process pool, a Ray cluster)."""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import textwrap
import time
import zlib
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from rover_fw.eval.sweep import RESULTS_FILE, read_results, run_sweep
from rover_fw.eval.trial import TrialResult, TrialSpec

ROOT = Path(__file__).resolve().parents[2]


def specs(n_seeds: int = 3) -> list[TrialSpec]:
    pairs = [("A", "B", (0.0, 0.0), (3.0, 4.0)), ("B", "A", (3.0, 4.0), (0.0, 0.0))]
    return [
        TrialSpec(method, a, b, pa, pb, seed=seed)
        for method in ("walk", "bounce")
        for a, b, pa, pb in pairs
        for seed in range(n_seeds)
    ]


def fake_trial(spec: TrialSpec) -> TrialResult:
    """A stand-in method: a seeded outcome from the spec alone, finishing out of order."""
    rng = np.random.default_rng(zlib.crc32(spec.key.encode()))
    time.sleep(0.05 * (spec.seed % 3))  # later seeds finish later than earlier ones
    length = float(math.dist(spec.source_xy, spec.target_xy) * (1 + 5 * rng.random()))
    ok = bool(rng.random() > 0.3)
    return TrialResult(
        spec, ok, length if ok else math.inf, "reached" if ok else "limit", trajectory=[(0, 0)]
    )


class Counting:
    """Runs :func:`fake_trial` in this process and remembers what it was asked."""

    def __init__(self, fail: set[str] = frozenset()) -> None:
        self.asked: list[str] = []
        self.fail = fail

    def __call__(self, spec: TrialSpec) -> TrialResult:
        self.asked.append(spec.key)
        if spec.key in self.fail:
            raise RuntimeError("renderer gone")
        return fake_trial(spec)


def comparable(results: list[TrialResult]) -> list[dict]:
    """Everything but the wall time, which no two runs share."""
    return [json.loads(replace(r, duration_s=0.0).to_json()) for r in results]


def test_pre_written_results_are_not_run_again(tmp_path: Path) -> None:
    all_specs = specs()
    with (tmp_path / RESULTS_FILE).open("w") as f:
        for spec in all_specs[:5]:
            f.write(fake_trial(spec).to_json() + "\n")
    runner = Counting()
    outcome = run_sweep(all_specs, runner, tmp_path, workers=1, progress=False)
    assert runner.asked == [s.key for s in all_specs[5:]]
    assert (outcome.ran, outcome.resumed, outcome.errors) == (len(all_specs) - 5, 5, [])
    assert [r.spec for r in outcome.results] == all_specs
    assert comparable(outcome.results) == comparable([fake_trial(s) for s in all_specs])
    again = run_sweep(all_specs, Counting(), tmp_path, workers=1, progress=False)
    assert again.ran == 0 and comparable(again.results) == comparable(outcome.results)


def test_a_killed_sweep_resumes_without_losing_or_repeating_trials(tmp_path: Path) -> None:
    """SIGKILL mid-sweep (no cleanup at all), then the same sweep again."""
    script = textwrap.dedent(
        f"""
        import sys, time
        sys.path.insert(0, {str(Path(__file__).parent)!r})
        from pathlib import Path
        from test_eval_sweep import fake_trial, specs
        from rover_fw.eval.sweep import run_sweep

        def slow(spec):
            time.sleep(0.3)
            return fake_trial(spec)

        run_sweep(specs(), slow, Path({str(tmp_path)!r}), workers=1, progress=False)
        """
    )
    proc = subprocess.Popen([sys.executable, "-c", script], cwd=ROOT)
    results = tmp_path / RESULTS_FILE
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and proc.poll() is None:
            if results.is_file() and results.read_text().count("\n") >= 3:
                break
            time.sleep(0.05)
        assert proc.poll() is None, "the sweep ended before it could be killed"
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    done_before = len(read_results(results)[0])
    assert 3 <= done_before < len(specs())
    runner = Counting()
    outcome = run_sweep(specs(), runner, tmp_path, workers=1, progress=False)
    assert len(runner.asked) == len(specs()) - done_before
    assert comparable(outcome.results) == comparable([fake_trial(s) for s in specs()])
    lines = [json.loads(line)["key"] for line in results.read_text().splitlines() if line]
    assert sorted(lines) == sorted(s.key for s in specs())  # each trial once


def test_malformed_lines_are_reported_with_file_and_line_and_skipped(tmp_path: Path) -> None:
    all_specs = specs(1)
    good = [fake_trial(s).to_json() for s in all_specs[:2]]
    missing_field = json.loads(good[1])
    del missing_field["spec"]["target_xy"]
    cut = fake_trial(all_specs[2]).to_json()[:40]  # a crash in the middle of a write
    path = tmp_path / RESULTS_FILE
    path.write_text(f"{good[0]}\nnot json at all\n\n{json.dumps(missing_field)}\n[1, 2]\n{cut}")
    runner = Counting()
    outcome = run_sweep(all_specs, runner, tmp_path, workers=1, progress=False)
    where = [p.split(": ", 1)[0] for p in outcome.malformed]
    assert where == [f"{path}:2", f"{path}:4", f"{path}:5", f"{path}:6"]
    assert all("malformed result skipped" in p for p in outcome.malformed)
    assert runner.asked == [s.key for s in all_specs[1:]]  # only line 1 was a usable result
    assert [r.spec for r in outcome.results] == all_specs
    # the cut line stays malformed but did not swallow the result appended after it
    known, problems = read_results(path)
    assert set(known) == {s.key for s in all_specs} and len(problems) == 4


def test_a_trial_that_raises_is_reported_not_recorded_and_retried(tmp_path: Path) -> None:
    all_specs = specs(1)
    broken = all_specs[1].key
    outcome = run_sweep(all_specs, Counting(fail={broken}), tmp_path, workers=1, progress=False)
    assert [s.key for s, _ in outcome.errors] == [broken]
    assert "RuntimeError: renderer gone" in outcome.errors[0][1]
    assert broken not in {r.spec.key for r in outcome.results}
    retry = Counting()
    again = run_sweep(all_specs, retry, tmp_path, workers=1, progress=False)
    assert retry.asked == [broken] and len(again.results) == len(all_specs)


def test_a_process_pool_gives_the_same_results_as_one_by_one(tmp_path: Path) -> None:
    """Completion order differs (later seeds sleep longer); the results do not."""
    one = run_sweep(specs(), fake_trial, tmp_path / "one", workers=1, progress=False)
    pool = run_sweep(specs(), fake_trial, tmp_path / "pool", workers=2, progress=False)
    assert pool.ran == len(specs()) and pool.errors == []
    assert comparable(pool.results) == comparable(one.results)
    assert [r.spec for r in pool.results] == specs()
    assert (tmp_path / "pool" / "logs").is_dir()  # the workers logged there, not on stderr


# --- the same sweep on a Ray cluster started here, on loopback only ------------------------


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def ray_cluster() -> Iterator[str]:
    """``ray start --head`` on 127.0.0.1, stopped in teardown with ``ray stop``."""
    ray = pytest.importorskip("ray", reason="ray is not installed (the `eval` extra)")
    ray_cli = shutil.which("ray", path=str(Path(sys.executable).parent))
    if ray_cli is None:
        pytest.skip("the ray command is not in this environment")
    port = _free_port()
    temp = tempfile.mkdtemp(prefix="ray-", dir="/tmp")  # short: Ray's socket paths have a limit
    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0"}
    start = [ray_cli, "start", "--head", f"--port={port}", "--node-ip-address=127.0.0.1"]
    start += [
        "--include-dashboard=false",
        "--num-cpus=2",
        f"--temp-dir={temp}",
        "--disable-usage-stats",
    ]
    done = subprocess.run(start, env=env, capture_output=True, text=True, timeout=180, check=False)
    try:
        if done.returncode != 0:
            pytest.fail(f"ray start failed: {done.stdout[-2000:]}{done.stderr[-2000:]}")
        ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])  # the stand-in method
        yield f"127.0.0.1:{port}"
    finally:
        subprocess.run([ray_cli, "stop"], env=env, capture_output=True, timeout=120, check=False)
        shutil.rmtree(temp, ignore_errors=True)


@pytest.mark.slow
def test_ray_gives_the_same_results_as_the_process_pool(tmp_path: Path, ray_cluster: str) -> None:
    pool = run_sweep(specs(), fake_trial, tmp_path / "pool", workers=2, progress=False)
    on_ray = run_sweep(
        specs(), fake_trial, tmp_path / "ray", ray_address=ray_cluster, progress=False
    )
    assert on_ray.errors == [] and on_ray.ran == len(specs())
    assert comparable(on_ray.results) == comparable(pool.results)
