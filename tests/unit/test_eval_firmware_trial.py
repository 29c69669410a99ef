"""A VL-Explore trial's mission config: the seed, the ablation of its variant (never one
left over from the config file), no live view; the variants of one seed start alike."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from rover_fw.config.schema import RoverConfig
from rover_fw.eval.firmware_trial import (
    ABLATIONS,
    ARRIVAL_RADIUS_M,
    FirmwareSettings,
    mission_config,
    report_dir,
    run_firmware_trial,
    start_heading,
)
from rover_fw.eval.trial import TrialSpec
from rover_fw.runtime.launch import MissionResult
from rover_fw.runtime.report import DONE, MissionSummary


def spec(method: str, seed: int = 4, **options: object) -> TrialSpec:
    return TrialSpec(method, "C", "N W", (0.0, 0.0), (1.0, 2.0), seed, tuple(options.items()))


@pytest.mark.parametrize("method", list(ABLATIONS))
def test_each_variant_runs_its_own_ablation_with_the_trial_seed(method: str) -> None:
    ablated = RoverConfig.model_validate({"ablation": {"look_around": False}})
    settings = FirmwareSettings("map.yaml", "out", config=ablated, perception="oracle")
    config = mission_config(spec(method), settings)
    assert config.ablation.model_dump() == ABLATIONS[method]
    assert config.sim.seed == 4 and config.pipeline.perception == "oracle"
    assert config.live_view.enabled is False and config.prompts.target_text == settings.target_text


def test_the_variants_of_one_seed_start_alike_and_report_apart() -> None:
    headings = {start_heading(spec(m)) for m in ABLATIONS}
    assert len(headings) == 1 and start_heading(spec("vl_explore", seed=5)) not in headings
    assert start_heading(spec("vl_explore", heading_deg=90.0)) == pytest.approx(1.5707963)
    folders = {report_dir(spec(m)) for m in ABLATIONS}
    assert len(folders) == 3
    assert report_dir(spec("vl_explore")) == "missions/vl_explore/C-N_W/seed4"


@pytest.mark.parametrize(("end", "arrived"), [((1.0, 0.9), True), ((1.0, 0.3), False)])
def test_done_counts_only_with_the_rover_at_the_bear(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, end: tuple[float, float], arrived: bool
) -> None:
    """The firmware's done reads the LiDAR's forward range, which a rack post also gives."""
    summary = MissionSummary(
        "bear",
        "oracle",
        DONE,
        "near-row target ahead",
        10.0,
        2.5,
        0.0,
        0.0,
        5.0,
        100,
        trajectory=[(0.0, 0.0, 0.0, 0.0), (10.0, *end, 0.0)],
    )

    def fake_mission(*args: object, **kwargs: object) -> MissionResult:
        return MissionResult(summary, tmp_path / "report.md", None)

    monkeypatch.setattr("rover_fw.eval.sim_mission.run_sim_mission", fake_mission)
    result = run_firmware_trial(
        spec("vl_explore"), FirmwareSettings("map.yaml", str(tmp_path), perception="oracle")
    )
    far = math.dist(end, (1.0, 2.0))
    assert result.success is arrived and (far <= ARRIVAL_RADIUS_M) is arrived
    if arrived:
        assert result.path_length_m == pytest.approx(2.5 + far)
    else:
        assert math.isinf(result.path_length_m) and result.reason.startswith("not arrived")
