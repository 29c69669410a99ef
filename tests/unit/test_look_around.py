"""Look-around: the turn on the FC heading, binning, smoothing, deviation reward, ranking, plot."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from support import perception

from hal.perception import Perception
from hal.types import wrap_angle
from rover_fw.runtime.look_around_plot import plot_look_around
from statemachine.angles import column_bearings, difference, row_weights
from statemachine.heading import HeadingHold
from statemachine.look_around import LookAroundResult, LookAroundScan, rank
from statemachine.settings import LookAround

HFOV = math.radians(90.0)
HeadingMap = Callable[[float], float]


def opening(*centres_deg: float, half_deg: float = 25.0, free: float = 0.8) -> HeadingMap:
    """Navigability by world heading: ``free`` within ``half_deg`` of a centre, -0.6 elsewhere."""

    def nav(heading: float) -> float:
        near = [
            abs(difference(heading, math.radians(c))) <= math.radians(half_deg) for c in centres_deg
        ]
        return free if any(near) else -0.6

    return nav


def frame(
    heading: float,
    stamp: float,
    nav: HeadingMap,
    target: HeadingMap | None = None,
    fam: HeadingMap | None = None,
) -> Perception:
    looks = [wrap_angle(heading + b) for b in column_bearings(3, HFOV)]
    row = lambda f, default: [f(h) if f else default for h in looks]  # noqa: E731
    return perception(stamp, nav=row(nav, 0.0), target=row(target, -0.5), fam=row(fam, 0.0))


def scan_world(
    nav: HeadingMap,
    *,
    start_deg: float = 0.0,
    trap_deg: float | None = None,
    settings: LookAround | None = None,
    target: HeadingMap | None = None,
    fam: HeadingMap | None = None,
    lag: float = 0.0,
    dt: float = 0.1,
) -> LookAroundResult:
    """Turn a full circle at the commanded rate; each frame is captured ``lag`` s before binning."""
    settings = settings or LookAround()
    scan = LookAroundScan(settings, HFOV, row_decay=0.7, detect_threshold=0.2)
    trap = None if trap_deg is None else math.radians(trap_deg)
    scan.begin(0.0, math.radians(start_deg), trap)
    t, unwrapped = 0.0, math.radians(start_deg)
    history = [(0.0, unwrapped)]
    while not scan.done(t):
        t += dt
        unwrapped += scan.yaw_rate() * dt
        history.append((t, unwrapped))
        scan.observe_heading(t, wrap_angle(unwrapped))
        captured = t - lag
        at = float(np.interp(captured, [h[0] for h in history], [h[1] for h in history]))
        scan.add_frame(frame(wrap_angle(at), captured, nav, target, fam))
    return scan.result(t)


def degrees(result: LookAroundResult) -> list[float]:
    return [round(math.degrees(c.heading)) for c in result.candidates]


def close(a_deg: float, b_deg: float, tol: float = 12.0) -> bool:
    return abs(math.degrees(difference(math.radians(a_deg), math.radians(b_deg)))) <= tol


# ---------------------------------------------------------------- angle helpers
def test_wrap_and_difference() -> None:
    assert wrap_angle(3 * math.pi) == pytest.approx(math.pi)
    assert wrap_angle(-math.pi) == pytest.approx(math.pi)
    assert difference(math.radians(170), math.radians(-170)) == pytest.approx(math.radians(-20))


def test_column_bearings_left_is_positive() -> None:
    assert np.degrees(column_bearings(3, HFOV)) == pytest.approx([30.0, 0.0, -30.0])
    assert row_weights(2, 0.5) == pytest.approx([2 / 3, 1 / 3])


def test_heading_hold_turns_the_short_way_to_the_chosen_heading() -> None:
    hold = HeadingHold(math.radians(8), gain=2.0)
    assert hold.yaw_rate(math.radians(170), math.radians(-170)) == pytest.approx(
        -2 * math.radians(20)
    )
    assert not hold.aligned(math.radians(170), math.radians(-170))
    assert hold.aligned(math.radians(175), math.radians(-178))


# ---------------------------------------------------------------- the turn
def test_full_turn_measured_on_the_fc_heading_across_the_wrap() -> None:
    result = scan_world(opening(90), start_deg=170)
    assert result.complete and result.turned >= 2 * math.pi
    assert result.finished == pytest.approx(2 * math.pi / 0.8, abs=0.11)


def test_turn_rate_and_stop() -> None:
    scan = LookAroundScan(LookAround(yaw_rate_rad_s=0.5), HFOV, 0.7, 0.2)
    scan.begin(0.0, 0.0)
    assert scan.yaw_rate() == 0.5
    for i in range(1, 80):
        scan.observe_heading(i * 0.1, wrap_angle(i * 0.1))  # 1 rad/s actual
    assert scan.done(8.0) and scan.yaw_rate() == 0.0


def test_heading_that_does_not_change_ends_on_timeout() -> None:
    scan = LookAroundScan(LookAround(timeout_s=3.0), HFOV, 0.7, 0.2)
    scan.begin(0.0, 0.0)
    for i in range(1, 30):
        scan.observe_heading(i * 0.1, 0.0)
        scan.add_frame(frame(0.0, i * 0.1, opening(0)))
    assert not scan.done(2.9) and scan.done(3.0)
    result = scan.result(3.0)
    assert not result.complete
    assert close(degrees(result)[0], 0.0, tol=30)  # only what it saw, but still a choice


def test_heading_unknown_at_begin_waits_for_the_first_one() -> None:
    scan = LookAroundScan(LookAround(), HFOV, 0.7, 0.2)
    scan.begin(0.0, None)
    scan.add_frame(frame(0.0, 0.0, opening(0)))
    assert scan.frames == 0 and scan.skipped == 1
    scan.observe_heading(0.1, 1.0)
    assert scan.start_heading == pytest.approx(1.0) and scan.turned == 0.0


# ---------------------------------------------------------------- ranking
def test_best_opening_is_c0() -> None:
    result = scan_world(opening(120))
    assert close(degrees(result)[0], 120)
    assert not result.candidates[0].target


def test_late_frames_are_binned_at_their_capture_heading() -> None:
    # 0.6 s of latency at 0.8 rad/s is 27 deg: without interpolation C0 would be off by that
    result = scan_world(opening(-60, half_deg=15), lag=0.6)
    assert close(degrees(result)[0], -60, tol=8)


def test_gaussian_prefers_wide_free_space_over_a_narrow_better_spike() -> None:
    raw = np.full(72, -0.6)  # 5 deg bins
    raw[0] = 1.0  # a narrow gap that scores best
    raw[26:46] = 0.7  # a 100 deg wide hallway around 180 deg
    _, score, candidates = rank(raw, np.full(72, -0.5), LookAround(bin_deg=5.0), None, 0.2)
    assert int(np.nanargmax(raw)) == 0
    assert close(math.degrees(candidates[0].heading), 180, tol=10)
    assert score[36] > score[0]


def test_deviation_reward_turns_away_from_the_trap_heading() -> None:
    ahead, back = opening(0, free=0.8), opening(180, free=0.6)
    two_ways = lambda h: max(ahead(h), back(h))  # noqa: E731
    plain = scan_world(two_ways)  # no trap: no reward, the better way (back into the trap) wins
    assert close(degrees(plain)[0], 0) and close(degrees(plain)[1], 180)
    after_trap = scan_world(two_ways, trap_deg=0)
    assert close(degrees(after_trap)[0], 180)
    k = LookAround().deviation_reward
    away = np.abs([difference(c, 0.0) for c in after_trap.bin_centres])
    assert after_trap.score - after_trap.smoothed == pytest.approx(k * away / math.pi)
    ablated = scan_world(two_ways, trap_deg=0, settings=LookAround(deviation_reward=0.0))
    assert close(degrees(ablated)[0], 0)


def test_target_sighting_ranks_first() -> None:
    target = lambda h: 0.6 if abs(difference(h, math.radians(-100))) < math.radians(15) else -0.4  # noqa: E731
    result = scan_world(opening(45), target=target)
    first = result.candidates[0]
    assert first.target and first.target_score == pytest.approx(0.6)
    assert close(math.degrees(first.heading), -100, tol=20)
    assert any(close(d, 45) for d in degrees(result)[1:])


def test_familiar_opening_ranks_below_an_unexplored_one() -> None:
    fam = lambda h: 1.0 if abs(difference(h, math.radians(0))) < math.radians(40) else 0.0  # noqa: E731
    result = scan_world(opening(0, 180), fam=fam)
    assert close(degrees(result)[0], 180)


def test_candidate_count_and_separation() -> None:
    result = scan_world(
        opening(0, 60, 120, 180, 240, 300, half_deg=10),
        settings=LookAround(max_candidates=3, min_separation_deg=50),
    )
    assert len(result.candidates) == 3
    hs = [c.heading for c in result.candidates]
    assert all(abs(difference(a, b)) >= math.radians(50) for a in hs for b in hs if a is not b)


def test_unseen_bins_are_filled_from_neighbours_and_all_unseen_gives_nothing() -> None:
    settings = LookAround(bin_deg=10.0, sigma_deg=20.0)
    raw = np.full(36, np.nan)
    raw[[0, 1, 3, 4]] = 0.5
    smoothed, _, candidates = rank(raw, np.full(36, np.nan), settings, None, 0.2)
    assert smoothed[2] == pytest.approx(0.5)  # a gap between seen bins
    assert candidates and math.degrees(candidates[0].heading) < 50
    _, _, none = rank(np.full(36, np.nan), np.full(36, np.nan), settings, None, 0.2)
    assert none == ()


def test_bins_must_divide_the_circle() -> None:
    with pytest.raises(ValueError, match="divide 360"):
        LookAround(bin_deg=7.0)


# ---------------------------------------------------------------- the plot
def test_polar_plot_is_written(tmp_path: Path) -> None:
    target = lambda h: 0.5 if abs(difference(h, math.radians(-100))) < math.radians(15) else -0.4  # noqa: E731
    result = scan_world(opening(10, 170), trap_deg=10, target=target)
    out = plot_look_around(result, tmp_path / "log" / "look_around.png")
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000
