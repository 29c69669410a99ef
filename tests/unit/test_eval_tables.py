"""The sweep's tables and figures from results alone: per-pair lengths with failures marked
and VL-Explore reports linked, the overall metrics, EPS, and the same tables whatever order
the results come in."""

from __future__ import annotations

import csv
import math
import random
from pathlib import Path

import numpy as np
import pytest

from rover_fw.cli.bench_table import BUNDLED_MAP
from rover_fw.eval.grid import EvalGrid, Pair, load_grid
from rover_fw.eval.plots import write_plots
from rover_fw.eval.tables import (
    Evaluation,
    PairCell,
    cell_text,
    evaluate,
    overall_markdown,
    per_pair_markdown,
    write_tables,
)
from rover_fw.eval.trial import TrialResult, TrialSpec

PAIRS = [
    Pair("start", "target", (0.0, -1.0), (-5.8, 1.0)),
    Pair("start", "aisle", (0.0, -1.0), (3.6, -3.0)),
]
METHODS = ["random_walk", "bug2_left", "vl_explore", "vl_explore_no_look_around"]


@pytest.fixture(scope="module")
def grid() -> EvalGrid:
    return load_grid(BUNDLED_MAP, 0.22)


def result(method: str, pair: Pair, seed: int, length: float, **extra: object) -> TrialResult:
    spec = TrialSpec(method, pair.source, pair.target, pair.source_xy, pair.target_xy, seed)
    trajectory = [pair.source_xy, pair.target_xy] if math.isfinite(length) else [pair.source_xy]
    return TrialResult(spec, math.isfinite(length), length, trajectory=trajectory, extra=extra)


def mission(method: str, pair: Pair, seed: int, length: float) -> TrialResult:
    folder = f"missions/{method}/{pair.source}-{pair.target}/seed{seed}"
    return result(method, pair, seed, length, report_dir=folder, perception="oracle")


@pytest.fixture(scope="module")
def results() -> list[TrialResult]:
    rng = np.random.default_rng(3)
    out = [
        result("random_walk", pair, seed, float(rng.uniform(20, 400)) if seed % 10 else math.inf)
        for pair in PAIRS
        for seed in range(40)
    ]
    out += [result("bug2_left", PAIRS[0], 0, 12.0), result("bug2_left", PAIRS[1], 0, math.inf)]
    out += [mission("vl_explore", PAIRS[0], s, 8.0 + s) for s in range(3)]
    out += [mission("vl_explore", PAIRS[1], 0, math.inf)]
    out += [mission("vl_explore_no_look_around", p, 0, 9.0) for p in PAIRS]
    return out


@pytest.fixture(scope="module")
def ev(results: list[TrialResult], grid: EvalGrid) -> Evaluation:
    return evaluate(results, grid, PAIRS, METHODS)


def test_a_cell_gives_mean_and_std_over_successes_and_marks_failures() -> None:
    pair = PAIRS[0]
    assert cell_text(PairCell(pair, "m", 3, [10.0, 14.0])) == "12.00 ± 2.00 (✗ 1/3)"
    assert cell_text(PairCell(pair, "m", 1, [6.5])) == "6.50"
    assert cell_text(PairCell(pair, "m", 2, [])) == "✗ all 2 failed"
    assert cell_text(PairCell(pair, "m", 0, [])) == "-"
    linked = cell_text(PairCell(pair, "vl", 2, [8.0], ["missions/a", "missions/b"]))
    assert linked == "8.00 (✗ 1/2) [1](missions/a/report.md) [2](missions/b/report.md)"


def test_the_per_pair_table_has_a_row_per_pair_and_links_every_mission(ev: Evaluation) -> None:
    text = per_pair_markdown(ev)
    rows = [line for line in text.splitlines() if line.startswith("| start -> ")]
    assert len(rows) == 2
    first = rows[0].split(" | ")
    d, geodesic = float(first[1]), float(first[2])
    assert 0 < d <= geodesic < 7.0  # the wave's first arrival, the string-pulled shortest path
    assert first[4] == "12.00"  # bug2_left, one trial
    assert first[5].startswith("9.00 ± 0.82 [1](missions/vl_explore/start-target/seed0/report.md)")
    assert "[3](missions/vl_explore/start-target/seed2/report.md)" in first[5]
    assert "✗ all 1 failed" in rows[1].split(" | ")[4]  # bug2_left failed the second pair


def test_the_overall_table_gives_r_l_and_both_spls(ev: Evaluation) -> None:
    rows = {row.label: row for row in ev.overall}
    bug = rows["bug2_left"].summary
    d0 = ev.baseline_m["start", "target"]
    g0 = ev.geodesic_m["start", "target"]
    assert bug.success_rate == pytest.approx(0.5)
    assert bug.mean_inverse_length == pytest.approx(d0 / 12.0)
    assert bug.spl_baseline == pytest.approx(d0 / 12.0 / 2)
    assert bug.spl_geodesic == pytest.approx(g0 / 12.0 / 2)
    vl = rows["vl_explore"].summary
    assert vl.trials == 4 and vl.success_rate == pytest.approx(0.75)
    # only the traversal methods are read at fixed success rates
    assert {"random_walk @ R=50%", "random_walk @ R=80%"} <= set(rows)
    assert not any(label.startswith(("bug2_left @", "vl_explore @")) for label in rows)
    assert rows["random_walk @ R=50%"].summary.success_rate == pytest.approx(0.5)


def test_eps_is_zero_on_the_random_walk_and_higher_for_better_methods(ev: Evaluation) -> None:
    assert ev.eps_model is not None, ev.eps_note
    rows = {row.label: row for row in ev.overall}
    assert abs(rows["random_walk @ R=50%"].eps) < 0.1
    assert rows["vl_explore"].eps > rows["random_walk"].eps
    assert "EPS" in overall_markdown(ev) and "fitted to the random_walk curve" in ev.eps_note


def test_without_random_walks_eps_is_missing_and_said_why(
    results: list[TrialResult], grid: EvalGrid
) -> None:
    ev = evaluate([r for r in results if r.spec.method != "random_walk"], grid, PAIRS, METHODS)
    assert ev.eps_model is None and "random_walk" in ev.eps_note
    assert all(math.isnan(row.eps) for row in ev.overall)
    assert "| n/a |" in overall_markdown(ev)


def test_the_tables_do_not_depend_on_the_order_of_the_results(
    results: list[TrialResult], grid: EvalGrid, ev: Evaluation
) -> None:
    shuffled = list(results)
    random.Random(1).shuffle(shuffled)
    again = evaluate(shuffled, grid, PAIRS, METHODS)
    assert per_pair_markdown(again) == per_pair_markdown(ev)
    assert overall_markdown(again) == overall_markdown(ev)


def test_the_csv_files_hold_the_same_numbers(ev: Evaluation, tmp_path: Path) -> None:
    written = write_tables(ev, tmp_path)
    assert [p.name for p in written] == ["per_pair.md", "per_pair.csv", "overall.md", "overall.csv"]
    with (tmp_path / "per_pair.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == len(PAIRS) * len(METHODS)
    vl = next(r for r in rows if r["method"] == "vl_explore" and r["target"] == "target")
    assert (vl["trials"], vl["successes"], vl["mean_m"]) == ("3", "3", "9.0000")
    assert vl["reports"].split(";")[0] == "missions/vl_explore/start-target/seed0"
    with (tmp_path / "overall.csv").open() as f:
        overall = {(r["method"], r["read_at_r"]): r for r in csv.DictReader(f)}
    assert float(overall["bug2_left", ""]["r"]) == pytest.approx(0.5)
    assert float(overall["random_walk", "0.5"]["r"]) == pytest.approx(0.5)


def test_the_figures_include_the_ablation_when_two_variants_ran(
    ev: Evaluation, grid: EvalGrid, tmp_path: Path
) -> None:
    written = write_plots(ev, grid, tmp_path)
    names = sorted(str(p.relative_to(tmp_path)) for p in written)
    assert names == [
        "ablation.png",
        "r_vs_l.png",
        "trajectories/start-aisle.png",
        "trajectories/start-target.png",
    ]
    for path in written:
        assert path.read_bytes()[:4] == b"\x89PNG"
    one_variant = evaluate(ev.of("vl_explore"), grid, PAIRS, ["vl_explore"])
    assert "ablation.png" not in {p.name for p in write_plots(one_variant, grid, tmp_path / "b")}
