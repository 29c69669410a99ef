"""Trap detector: the distance-over-window rule and the held proximity halt rule."""

from __future__ import annotations

import pytest

from statemachine.settings import Trap
from statemachine.trap import TrapDetector


def feed(
    det: TrapDetector,
    speed: float,
    until: float,
    *,
    dt: float = 0.1,
    t0: float = 0.0,
    d0: float = 0.0,
    halted: bool = False,
) -> list[tuple[float, str]]:
    """Drive at constant ``speed`` from t0 to ``until``; return (time, rule) of every verdict."""
    out = []
    n = round((until - t0) / dt)
    for i in range(n + 1):
        t = t0 + i * dt
        verdict = det.update(t, d0 + speed * (t - t0), halted)
        if verdict is not None:
            out.append((round(t, 6), verdict.rule))
    return out


def test_never_trapped_before_a_full_window() -> None:
    det = TrapDetector(Trap())
    assert feed(det, speed=0.0, until=4.9) == []


def test_standing_still_is_a_trap_once_the_window_is_full() -> None:
    det = TrapDetector(Trap())
    verdicts = feed(det, speed=0.0, until=5.5)
    assert verdicts[0] == (5.0, "distance")


@pytest.mark.parametrize(
    ("speed", "trapped"), [(0.02, True), (0.039, True), (0.041, False), (0.5, False)]
)
def test_threshold_is_0_2_m_in_5_s(speed: float, trapped: bool) -> None:
    det = TrapDetector(Trap())
    assert bool(feed(det, speed=speed, until=12.0)) is trapped


def test_window_slides() -> None:
    det = TrapDetector(Trap())
    assert feed(det, speed=0.3, until=10.0) == []
    # it stops at 10 s: the last 5 s hold 0.3 m/s x (15 - t) of motion, < 0.2 m once t > 14.33
    verdicts = feed(det, speed=0.0, until=16.0, t0=10.0, d0=3.0)
    assert verdicts[0] == (14.4, "distance")


def test_configurable_window_and_distance() -> None:
    det = TrapDetector(Trap(window_s=2.0, min_distance_m=1.0))
    verdicts = feed(det, speed=0.4, until=3.0)  # 0.8 m in 2 s < 1 m
    assert verdicts[0] == (2.0, "distance")


def test_held_halt_is_a_trap_after_the_timeout() -> None:
    det = TrapDetector(Trap(halt_timeout_s=2.0, window_s=100.0))
    assert feed(det, speed=0.0, until=1.9, halted=True) == []
    verdict = det.update(2.0, 0.0, True)
    assert verdict is not None and verdict.rule == "halt" and "2.0 s" in verdict.reason


def test_a_break_in_the_halt_restarts_its_timer() -> None:
    det = TrapDetector(Trap(halt_timeout_s=2.0, window_s=100.0, max_halts=0))
    feed(det, speed=0.0, until=1.5, halted=True)
    assert det.update(1.6, 0.0, False) is None
    assert feed(det, speed=0.0, until=3.5, t0=1.7, halted=True) == []


def test_reset_forgets_the_history() -> None:
    det = TrapDetector(Trap())
    feed(det, speed=0.0, until=4.0)
    det.reset(4.0, 0.0)
    assert feed(det, speed=0.0, until=8.9, t0=4.1) == []
    assert det.update(9.0, 0.0, False) is not None


def test_reason_names_the_numbers() -> None:
    det = TrapDetector(Trap())
    feed(det, speed=0.0, until=4.9)
    verdict = det.update(5.0, 0.05, False)
    assert verdict is not None
    assert "0.050 m" in verdict.reason and "5.0 s" in verdict.reason


def bumps(
    det: TrapDetector, starts: list[float], held: float = 0.5, dt: float = 0.02, t0: float = 0.0
) -> list[tuple[float, str, str]]:
    """Short halts beginning at ``starts`` (each ``held`` s, driving between); the verdicts."""
    out = []
    t = t0
    end = starts[-1] + held + 0.2
    while t <= end:
        halted = any(s <= t < s + held for s in starts)
        verdict = det.update(round(t, 6), 0.1 * t, halted)
        if verdict is not None:
            out.append((round(t, 2), verdict.rule, verdict.reason))
        t += dt
    return out


def test_repeated_short_halts_are_a_trap() -> None:
    # the mission commands zero while halted, so each halt clears after resume_clear_s
    det = TrapDetector(Trap(max_halts=3, window_s=5.0, halt_timeout_s=2.0))
    verdicts = bumps(det, [1.0, 1.6, 2.2])
    assert verdicts[0][:2] == (2.2, "halts")
    assert "3 times" in verdicts[0][2]


def test_halts_spread_wider_than_the_window_are_no_trap() -> None:
    det = TrapDetector(Trap(max_halts=3, window_s=5.0, min_distance_m=0.2))
    assert bumps(det, [1.0, 4.0, 7.0]) == []  # at most two within any 5 s, and it moves


def test_halt_count_rule_can_be_switched_off_and_resets() -> None:
    off = TrapDetector(Trap(max_halts=0))
    assert bumps(off, [1.0, 1.6, 2.2, 2.8]) == []
    det = TrapDetector(Trap(max_halts=3))
    assert bumps(det, [1.0, 1.6]) == []
    det.reset(2.3, 0.23)  # a new behaviour started: earlier halts do not count
    assert bumps(det, [2.5], t0=2.3) == []
    again = TrapDetector(Trap(max_halts=3))  # the same halts without the reset
    assert bumps(again, [1.0, 1.6, 2.5])[0][1] == "halts"
