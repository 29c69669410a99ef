"""``rover-fw bench``: suite discovery and the medians table (no benchmark is run here)."""

from __future__ import annotations

from pathlib import Path

import pytest

from rover_fw.cli import main
from rover_fw.cli.bench_cmd import BENCH_DIR, median_table, suites


def test_suites_are_the_bench_files(tmp_path: Path) -> None:
    assert "perception" in suites()
    assert suites()["perception"] == BENCH_DIR / "test_bench_perception.py"
    (tmp_path / "test_bench_decision.py").write_text("")
    (tmp_path / "test_sim_bench.py").write_text("")
    (tmp_path / "helper.py").write_text("")
    assert list(suites(tmp_path)) == ["decision", "sim"]


def test_median_table_from_pytest_benchmark_json() -> None:
    report = {
        "machine_info": {"cpu": {"brand_raw": "Test CPU", "count": 2}, "python_version": "3.11"},
        "benchmarks": [
            {
                "name": "ort_int8_6_tiles",
                "fullname": "tests/bench/test_bench_perception.py::test_ort_6_tiles[int8]",
                "stats": {"median": 0.2031, "iqr": 0.0105, "rounds": 10},
            }
        ],
    }
    table = median_table(report, (1.5, 1.0, 0.5))
    lines = table.splitlines()
    assert lines[0] == "| suite | benchmark | median (ms) | IQR (ms) | rounds |"
    assert lines[2] == "| perception | ort_int8_6_tiles | 203.10 | 10.50 | 10 |"
    assert "Test CPU, 2 cores" in table and "load average at start 1.50" in table


def test_bench_list_and_unknown_suite(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "--list"]) == 0
    assert "perception" in capsys.readouterr().out
    assert main(["bench", "nonsense"]) == 2
    assert "unknown suite(s) nonsense" in capsys.readouterr().err
