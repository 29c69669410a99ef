"""Lockstep missions: the same firmware on one thread, repeatable to the last bit.

``sim.mode: lockstep`` swaps the wire-level rig (real drivers, threads) for in-process
devices stepped in turn with the firmware (rover_fw/runtime/lockstep.py). The same map,
pair, seed and settings must give the same mission: outcome, every trajectory sample,
the transitions. Two runs of the bundled warehouse mission (bear in view from the start,
about 13 s simulated) are compared here; a different seed must give a different one, so
the comparison can fail. The render worker (``sim.render_worker``) changes nothing: the
mission drawn in process is the same, with the camera's latency and without it.
"""

from __future__ import annotations

import multiprocessing
import threading
from pathlib import Path

import pytest

from rover_fw.config.schema import RoverConfig

pytestmark = pytest.mark.slow

TARGET = "a brown teddy bear"


def mission(map_path: Path, out: Path, seed: int, **sim: object):
    from rover_fw.eval.sim_mission import run_sim_mission

    config = RoverConfig.model_validate(
        {
            "sim": {"mode": "lockstep", "seed": seed, **sim},
            "pipeline": {"perception": "oracle"},
            "live_view": {"enabled": False},
        }
    )
    return run_sim_mission(config, map_path, target=TARGET, out_dir=out, timeout_s=300).summary


@pytest.fixture(scope="module")
def runs(bundled_map: Path, tmp_path_factory: pytest.TempPathFactory) -> list:
    pytest.importorskip("pybullet")
    before = {t.name for t in threading.enumerate()}
    out = tmp_path_factory.mktemp("lockstep")
    result = [mission(bundled_map, out / f"run{i}", seed) for i, seed in enumerate((0, 0, 5))]
    here = {"render_worker": False}
    result.append(mission(bundled_map, out / "in-process", 0, **here))
    at_once = {"camera_latency_s": 0.0}
    result.append(mission(bundled_map, out / "at-once", 0, **at_once))
    result.append(mission(bundled_map, out / "at-once-in-process", 0, **at_once, **here))
    assert {t.name for t in threading.enumerate()} <= before | {"MainThread"}
    assert not multiprocessing.active_children()  # every render worker stopped
    return result


def test_a_lockstep_mission_finds_the_bear(runs: list) -> None:
    first = runs[0]
    assert first.outcome == "done", first.reason
    assert first.contacts == 0
    assert first.extra["simulation"].startswith("lockstep")


def same(a, b) -> None:
    assert a.outcome == b.outcome
    assert a.trajectory == b.trajectory
    assert a.transitions == b.transitions
    assert a.duration_s == b.duration_s


def test_the_same_seed_gives_the_same_mission(runs: list) -> None:
    same(runs[0], runs[1])


def test_another_seed_gives_another_mission(runs: list) -> None:
    assert runs[2].trajectory != runs[0].trajectory


def test_the_render_worker_changes_no_mission(runs: list) -> None:
    same(runs[0], runs[3])
    same(runs[4], runs[5])
    assert runs[4].outcome == "done" and runs[4].trajectory != runs[0].trajectory
