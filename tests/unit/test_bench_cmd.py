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


def _run(n: int, start: float = 0.0):
    """n decisions, one every 0.125 s, each captured 0.15 s before it came out; 50 Hz ticks."""
    from rover_fw.runtime.perf import Run
    from rover_fw.runtime.pipeline import Packet

    stages = {"preprocess": 0.005, "inference": 0.1, "correlation": 0.001, "decision": 0.0}
    done = [start + 0.125 * i for i in range(n)]
    packets = [Packet(i, t - 0.15, None, dict(stages)) for i, t in enumerate(done)]
    return Run(packets, done, [start + 0.02 * k for k in range(int(6.25 * n))])


def test_perf_rows_are_the_papers_columns() -> None:
    from rover_fw.runtime.perf import WINDOW, summarise

    # two runs an hour apart: throughput windows never span the gap between them
    stats = summarise([_run(2 * WINDOW + 1), _run(2 * WINDOW + 1, start=3600.0)])
    assert stats["decisions"] == 4 * WINDOW + 2
    assert stats["stage_ms"]["inference"] == pytest.approx(100.0)
    assert stats["delay_ms"] == pytest.approx(150.0) and stats["delay_p95_ms"] == pytest.approx(150)
    assert stats["throughput"] == pytest.approx(8.0) and stats["throughput_std"] == pytest.approx(0)
    assert stats["period_ms"] == pytest.approx(125.0)
    assert stats["control_hz"] == pytest.approx(50.0)
    with pytest.raises(ValueError, match="need runs of at least"):
        summarise([_run(WINDOW)])


def test_perf_table_ratios_against_sequential_torch() -> None:
    import json

    from rover_fw.runtime.perf import Header, Row, Table

    def row(mode: str, encoder: str, inference: float, rate: float) -> Row:
        stages = {"preprocess": 5.0, "inference": inference, "correlation": 1.0, "decision": 0.2}
        return Row(
            mode,
            encoder,
            None,
            30,
            stages,
            1000 / rate,
            1000 / rate,
            1100 / rate,
            rate,
            0.1,
            1000 / rate,
            49.5,
            25.0,
        )

    header = Header("Test CPU", "Linux x86_64", "3.11", {"threads": 2}, (1.0, 1.0, 1.0), {}, "x")
    table = Table(
        header,
        [
            row("concurrent", "onnx int8 (cpu)", 95.0, 10.0),
            row("sequential", "torch fp32 (cpu)", 300.0, 3.0),
        ],
    )
    assert table.baseline().encoder == "torch fp32 (cpu)"
    text = table.markdown()
    assert "| concurrent | onnx int8 (cpu) | reference | 5.00 | 95.0 |" in text
    assert "| 10.00 ± 0.10 | 3.33 | 3.33 | +5% | 49.5 |" in text  # 1/10 s vs 95 ms: +5%
    assert "CPU: Test CPU" in text and "Command: `x`" in text
    data = json.loads(table.to_json())
    assert data["rows"][0]["period_overhead"] == pytest.approx(100 / 95 - 1)
    assert data["baseline"]["encoder"] == "torch fp32 (cpu)"


def test_bench_without_a_suite_is_the_table_and_all_is_every_suite(monkeypatch) -> None:
    from rover_fw.cli import bench_table

    seen = []
    monkeypatch.setattr(bench_table, "run", lambda args: seen.append(args.frames) or 0)
    assert main(["bench", "--frames", "7"]) == 0 and seen == [7]
    ran = []
    monkeypatch.setattr(
        "rover_fw.cli.bench_cmd.subprocess.run",
        lambda cmd, check: ran.append(cmd) or type("Done", (), {"returncode": 5})(),
    )
    assert main(["bench", "all"]) == 5  # the stand-in pytest wrote no report: its exit code
    assert all(str(p) in ran[0] for p in suites().values())
