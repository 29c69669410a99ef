"""Mission recordings kept within their disk budget, oldest first, the newest always kept."""

from __future__ import annotations

import os
from pathlib import Path

from rover_fw.cli import main
from rover_fw.deploy.rotation import entries, prune


def _mission(folder: Path, name: str, size: int, mtime: float) -> Path:
    path = folder / name
    (path / "sub").mkdir(parents=True)
    for file, n in (("rec.mcap", size - 100), ("sub/report.md", 100)):
        (path / file).write_bytes(b"x" * n)
        os.utime(path / file, (mtime, mtime))
    return path


def test_oldest_missions_go_until_the_rest_fit(tmp_path: Path) -> None:
    for i, name in enumerate(["20260101-a", "20260102-b", "20260103-c", "20260104-d"]):
        _mission(tmp_path, name, 1000, 1_000_000 + i)
    assert [e.size for e in entries(tmp_path)] == [1000] * 4
    removed = prune(tmp_path, 2500)
    assert [e.path.name for e in removed] == ["20260101-a", "20260102-b"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["20260103-c", "20260104-d"]


def test_the_newest_stays_even_over_budget_and_dry_run_deletes_nothing(tmp_path: Path) -> None:
    _mission(tmp_path, "old", 5000, 1_000_000)
    _mission(tmp_path, "new", 5000, 2_000_000)
    assert [e.path.name for e in prune(tmp_path, 0, dry_run=True)] == ["old"]
    assert len(list(tmp_path.iterdir())) == 2
    assert [e.path.name for e in prune(tmp_path, 0)] == ["old"]
    assert [p.name for p in tmp_path.iterdir()] == ["new"]


def test_age_is_the_newest_file_inside_not_the_name(tmp_path: Path) -> None:
    _mission(tmp_path, "a-written-last", 1000, 3_000_000)
    _mission(tmp_path, "z-written-first", 1000, 1_000_000)
    assert [e.path.name for e in prune(tmp_path, 1000)] == ["z-written-first"]


def test_cli_prunes_by_budget(tmp_path: Path, capsys) -> None:
    for i in range(3):
        _mission(tmp_path, f"m{i}", 400_000_000 // 1000, 1_000_000 + i)
    assert main(["recordings", "prune", str(tmp_path), "--budget-gb", "0.0009"]) == 0
    assert "deleted 1 entries" in capsys.readouterr().out
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m1", "m2"]
    assert main(["recordings", "prune", str(tmp_path / "missing"), "--budget-gb", "1"]) == 0
