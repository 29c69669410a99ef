"""The test kit's own promises: a wait that says what it missed, a clock that only moves by hand."""

from __future__ import annotations

import pytest
from support import ManualClock, perception, wait_until
from support.mission import MissionRig

from statemachine.table import IDLE, LOOK_AROUND


def test_wait_until_returns_the_first_truthy_value() -> None:
    values = iter([None, 0, "found"])
    assert wait_until(lambda: next(values), what="a value", interval=0.0) == "found"


def test_wait_until_names_what_it_waited_for_and_how_long() -> None:
    with pytest.raises(AssertionError, match=r"waited 0.05 s for the door to open") as info:
        wait_until(lambda: False, what="the door to open", timeout=0.05, detail=lambda: "shut")
    assert str(info.value).endswith("\nshut")


def test_manual_clock_moves_only_when_told() -> None:
    clock = ManualClock(100.0)
    assert clock.now() == clock() == 100.0
    clock.sleep(0.1)
    clock.sleep(-1.0)  # nothing left to wait for
    assert clock.now() == 100.1
    stepping = ManualClock(50.0, step=0.001)
    assert stepping.now() < stepping.now()


def test_perception_spreads_a_row_over_both_rows() -> None:
    p = perception(2.0, nav=[0.1, 0.2, 0.3, 0.4])
    assert p.navigability.shape == p.target.shape == (2, 4)
    assert p.navigability[1].tolist() == [0.1, 0.2, 0.3, 0.4] and p.stamp == 2.0


def test_mission_rig_ticks_are_bounded() -> None:
    rig = MissionRig()
    assert rig.t == pytest.approx(0.1) and rig.state == IDLE
    with pytest.raises(AssertionError, match="not reached in 5 ticks"):
        rig.until(LOOK_AROUND, limit=5)
    assert rig.t == pytest.approx(0.6)
