"""Contacts, revisits and kill-switch halts in the mission report and the eval tables."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from rover_fw.eval.tables import FirmwareStats
from rover_fw.eval.trial import TrialResult, TrialSpec
from rover_fw.runtime.contacts import ContactLog, ControlView, classify
from rover_fw.runtime.report import MissionSummary, revisit_share, view_box, write_report


@dataclass(frozen=True)
class Touch:
    t: float
    x: float
    y: float
    kind: str = "wall"
    name: str = "walls"
    normal: tuple[float, float] = (0.0, -1.0)  # the wall is on the +y side


@dataclass
class Source:
    contacts: list[Touch] = field(default_factory=list)
    contact_count: int = 0

    def touch(self, touch: Touch) -> None:
        self.contacts.append(touch)
        self.contact_count += 1


def view(t: float, sent: tuple[float, float, float], halted: bool = False) -> ControlView:
    trips = ("lidar_proximity: obstacle",) if halted else ()
    return ControlView(t, sent, sent, halted, trips, 0.25, 0.0)


def test_a_slide_along_a_wall_is_one_episode_with_its_duration_and_count() -> None:
    source = Source([Touch(0.5, 0.0, 0.0)], 1)  # before the mission: not counted
    log = ContactLog(source)
    log.tick(view(0.0, (0.5, 0.3, 0.0)))
    for k in range(200):  # 2 s of sliding, one touch per 10 ms step
        source.touch(Touch(10.0 + 0.01 * k, 0.005 * k, 0.0))
        log.tick(view(0.01 * k, (0.5, 0.0, 0.0)))
    source.touch(Touch(13.0, 1.0, 0.0, kind="box", name="box_1", normal=(1.0, 0.0)))
    log.tick(view(3.0, (0.0, 0.0, 0.0), halted=True))
    episodes = log.episodes(started_at=10.0)
    assert log.count == 201
    assert [e.contacts for e in episodes] == [200, 1]
    slide, box = episodes
    assert slide.t == pytest.approx(0.0) and slide.duration_s == pytest.approx(1.99)
    assert slide.bearing_deg == pytest.approx(90.0)  # the wall was to the left
    assert slide.view is not None and slide.view.sent == (0.5, 0.3, 0.0)  # the tick before
    assert slide.cause == "sliding along it"
    assert box.kind == "box" and box.bearing_deg == pytest.approx(180.0)
    assert box.cause == "moving away"  # the tick before it drove off the box


@pytest.mark.parametrize(
    ("sent", "halted", "bearing_deg", "cause"),
    [
        ((0.0, 0.0, 0.0), True, 0.0, "halted"),
        ((0.0, 0.0, 1.0), False, 90.0, "turning"),
        ((1.0, 0.0, 0.0), False, 10.0, "driving into it"),
        ((0.0, -1.0, 0.0), False, -80.0, "driving into it"),
        ((1.0, 0.2, 0.0), False, 90.0, "sliding along it"),
        ((1.0, 0.0, 0.8), False, 80.0, "sliding along it while turning"),
        ((-1.0, 0.0, 0.0), False, 0.0, "moving away"),
    ],
)
def test_contact_causes(
    sent: tuple[float, float, float], halted: bool, bearing_deg: float, cause: str
) -> None:
    assert classify(view(0.0, sent, halted), math.radians(bearing_deg)) == cause


def test_a_contact_while_halted_names_the_motion_the_halt_came_too_late_for() -> None:
    turning_into = view(0.0, (1.0, 0.0, 1.5))
    halted = view(0.1, (0.0, 0.0, 0.0), halted=True)
    cause = classify(halted, math.radians(20.0), moving=turning_into)
    assert cause == "halted after driving into it while turning"


def test_driving_forward_is_no_revisit_and_coming_back_is() -> None:
    out = [(0.1 * k, 0.0) for k in range(101)]  # 10 m east
    assert revisit_share(out) == 0.0
    back = out + [(10.0 - 0.1 * k, 0.0) for k in range(1, 101)]
    assert revisit_share(back) == pytest.approx(0.5, abs=0.03)  # all of the way back
    assert math.isnan(revisit_share([(0.0, 0.0)]))


def test_turning_in_place_and_creeping_are_no_revisit() -> None:
    creep = [(0.001 * k, 0.0) for k in range(500)]  # 0.5 m in tiny steps, one cell
    assert revisit_share(creep) == 0.0


def test_report_lists_contacts_and_shows_start_target_and_path(tmp_path: Path) -> None:
    source = Source()
    log = ContactLog(source)
    log.tick(view(0.0, (0.8, 0.0, 0.0)))
    source.touch(Touch(4.0, 2.0, 0.0, normal=(-1.0, 0.0)))
    log.tick(view(0.02, (0.0, 0.0, 0.0), halted=True))
    summary = MissionSummary(
        target="a brown teddy bear",
        perception_source="oracle",
        outcome="failed",
        reason="distance limit",
        duration_s=20.0,
        path_length_m=8.0,
        decision_delay_p50_s=0.1,
        decision_delay_p95_s=0.2,
        decisions_per_s=9.0,
        frames=100,
        trajectory=[(0.0, 0.0, 0.0, 0.0), (10.0, 2.0, 0.0, 0.0), (20.0, 0.0, 0.0, 0.0)],
        supervisor_events=[(3.0, "lidar_proximity", "obstacle"), (5.0, "lidar_proximity", "x")],
        target_xy=(-6.0, 5.0),
        contacts=log.count,
        contact_episodes=log.episodes(0.0),
        revisit_share=0.5,
    )
    assert summary.halts_per_10m == pytest.approx(2.5)
    text = write_report(summary, tmp_path).read_text()
    assert "| contacts | 1 in 1 episodes |" in text
    assert "| revisits | 50.0 % of the path |" in text
    assert "| kill-switch halts per 10 m | 2.50 (2 halts) |" in text
    assert "| 4.00 | 0.00 | 1 | 2.00, 0.00 | wall walls | +0 | driving into it |" in text
    x0, x1, y0, y1 = view_box(np.array([(0.0, 0.0), (2.0, 0.0), (-6.0, 5.0)]), pad=1.0)
    assert (x0, x1, y0, y1) == (-7.0, 3.0, -1.0, 6.0)


def test_the_overall_table_sums_a_firmware_methods_contacts_revisits_and_halts() -> None:
    def trial(seed: int, **extra: object) -> TrialResult:
        spec = TrialSpec("vl_explore", "a", "b", (0.0, 0.0), (1.0, 0.0), seed)
        return TrialResult(spec, True, 10.0, extra=extra)

    mission = {"contacts": 3, "contact_episodes": 1, "proximity_halts": 2}
    results = [
        trial(0, driven_m=10.0, revisits=0.1, **mission),
        trial(1, driven_m=30.0, revisits=0.3, **mission),
        trial(2, driven_m=0.0, revisits=math.nan, **mission),  # never moved
    ]
    stats = FirmwareStats.of(results)
    assert stats is not None
    assert (stats.contacts, stats.episodes) == (9, 3)
    assert stats.revisits == pytest.approx(0.2)
    assert stats.halts_per_10m == pytest.approx(10.0 * 6 / 40.0)
    assert FirmwareStats.of([trial(0)]) is None  # a baseline's result has none of them
