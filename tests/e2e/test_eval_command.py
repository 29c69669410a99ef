"""``rover-fw eval`` as a user runs it: a tiny sweep on the bundled warehouse map.

One pair (the map's ``start`` to its ``target`` place), two cheap baselines and one
VL-Explore mission (the whole firmware against the simulated rover, a short timeout),
in a process pool; then the same command again, which resumes and runs nothing. Bad
input ends with exit 2 and a message naming what is wrong.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from rover_fw.cli import main

PAIRS = "SRC:\n  start: [0.0, -1.0]\nDST:\n  target: [-5.8, 1.0]\n"
METHODS = ["random_walk", "bug2_left", "vl_explore"]
RANDOM_WALKS = 6


def _eval(bundled_map: Path, pairs: Path, out: Path, *extra: str) -> int:
    argv = ["eval", "--map", str(bundled_map), "--pairs", str(pairs), "--out", str(out)]
    argv += ["--methods", *METHODS, "--seeds", "1", "--baseline-seeds", str(RANDOM_WALKS)]
    return main([*argv, "--workers", "2", "--timeout", "150", *extra])


@pytest.fixture(scope="module")
def sweep(bundled_map: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("eval")
    (root / "pairs.yaml").write_text(PAIRS)
    code = _eval(bundled_map, root / "pairs.yaml", root / "out")
    assert code == 0, f"rover-fw eval exited {code}"
    return root


@pytest.mark.slow
def test_every_trial_is_a_line_and_the_mission_kept_its_report(sweep: Path) -> None:
    lines = [json.loads(x) for x in (sweep / "out/results.jsonl").read_text().splitlines()]
    assert sorted(line["spec"]["method"] for line in lines) == sorted(
        ["random_walk"] * RANDOM_WALKS + ["bug2_left", "vl_explore"]
    )
    (mission,) = [line for line in lines if line["spec"]["method"] == "vl_explore"]
    extra = mission["extra"]
    assert mission["success"], mission["reason"]
    assert extra["perception"] in ("oracle", "clip") and extra["contacts"] == 0
    report = sweep / "out" / extra["report_dir"]
    assert (report / "report.md").is_file() and (report / "trajectory.png").is_file()
    assert mission["path_length_m"] >= 6.0  # at least the straight line from start to bear


@pytest.mark.slow
def test_the_tables_link_the_mission_and_the_figures_are_drawn(sweep: Path) -> None:
    out = sweep / "out"
    per_pair = (out / "per_pair.md").read_text()
    assert "| start -> target |" in per_pair
    assert "(missions/vl_explore/start-target/seed0/report.md)" in per_pair
    overall = (out / "overall.md").read_text()
    for method in METHODS:
        assert f"| {method} |" in overall
    assert "random_walk @ R=50%" in overall
    assert "missions/vl_explore/start-target/seed0" in (out / "per_pair.csv").read_text()
    for name in ("r_vs_l.png", "trajectories/start-target.png"):
        assert (out / "figures" / name).read_bytes()[:4] == b"\x89PNG", name


@pytest.mark.slow
def test_the_same_command_again_resumes_and_runs_nothing(
    sweep: Path, bundled_map: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    before = (sweep / "out/results.jsonl").read_text()
    assert _eval(bundled_map, sweep / "pairs.yaml", sweep / "out") == 0
    assert "(0 run now" in capsys.readouterr().out
    assert (sweep / "out/results.jsonl").read_text() == before


@pytest.mark.parametrize(
    "case",
    [
        ("--map", "nowhere/map.yaml", "nowhere/map.yaml: no such file"),
        ("--pairs", "no_src", "expected a SRC: mapping"),
        ("--methods", "teleport", "unknown method 'teleport'"),
        ("--pairs", "in_wall", "is not free for a robot"),
        ("--only", "start:nowhere", "--only: no pair 'start:nowhere' in the manifest"),
    ],
)
def test_bad_input_names_what_is_wrong_and_exits_2(
    case: tuple[str, str, str], bundled_map: Path, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    option, value, says = case
    files = {"no_src": "DST:\n  a: [0, 0]\n", "in_wall": "SRC:\n  a: [-7, 0]\nDST:\n  b: [0, -1]\n"}
    for name, text in files.items():
        (tmp_path / f"{name}.yaml").write_text(text)
    args = {"--map": str(bundled_map), "--out": str(tmp_path / "out"), "--methods": "bug2_left"}
    args[option] = str(tmp_path / f"{value}.yaml") if value in files else value
    assert main(["eval", *[x for kv in args.items() for x in kv]]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and says in err, err
    assert not (tmp_path / "out" / "results.jsonl").exists()


def test_only_runs_the_pairs_named(bundled_map: Path, tmp_path: Path) -> None:
    pairs = tmp_path / "pairs.yaml"
    both = "  start: [0.0, -1.0]\n  target: [-5.8, 1.0]\n"
    pairs.write_text(f"SRC:\n{both}DST:\n{both}")  # start -> target and target -> start
    out = tmp_path / "out"
    argv = ["eval", "--map", str(bundled_map), "--pairs", str(pairs), "--out", str(out)]
    assert main([*argv, "--methods", "bug2_left", "--workers", "1", "--only", "start:target"]) == 0
    lines = [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines()]
    assert [(x["spec"]["source"], x["spec"]["target"]) for x in lines] == [("start", "target")]
    table = (out / "per_pair.md").read_text()
    assert "| start -> target |" in table and "target -> start" not in table
