"""Where the wall time of a lockstep oracle mission goes, component by component.

``python -m tests.measure.time_shares [--map MAP] [--target-at PLACE|X,Y]
[--start PLACE|X,Y[,YAW_DEG]] [--sim-s S]`` (places as ``rover-fw sim`` takes them) runs
one lockstep mission (oracle perception, the default config) with a timer around each
of a few components and prints each one's wall seconds and share of the whole run (the
world's start-up and the report included). The components nest: the world loop's step
holds the physics, the simulated sensors and the camera's render.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import tempfile
import time
from collections import Counter
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any
from unittest import mock

from rover_fw.cli.bench_table import BUNDLED_MAP
from rover_fw.cli.sim_cmd import parse_start, parse_target_at
from rover_fw.middleware.familiarity import FamiliarityMiddleware
from rover_fw.runtime.firmware import Firmware
from rover_fw.runtime.supervisor import Supervisor
from sim_hal.oracle import Oracle
from sim_hal.world.loop import SimLoop
from sim_hal.world.render_worker import WorkerRender
from sim_hal.world.world import World
from statemachine.mission import Mission
from tests.measure.oracle_rtf import lockstep_mission

#: (owner, method, label): what gets a timer.
TIMED: list[tuple[type, str, str]] = [
    (SimLoop, "step", "world loop step (physics, sensors, render)"),
    (World, "render_async", "  camera render (drawn, or sent to the worker)"),
    (WorkerRender, "result", "  waiting for the render worker"),
    (World, "raycast", "  LiDAR ray cast"),
    (Oracle, "perceive", "oracle perception"),
    (Oracle, "truth", "  tile truth"),
    (Oracle, "points", "  world points"),
    (Oracle, "descriptors", "  place descriptors"),
    (Oracle, "_errors", "  error model"),
    (Oracle, "_observe", "  seen-views truth"),
    (FamiliarityMiddleware, "score", "  familiarity middleware"),
    (Firmware, "_update_odometry", "odometry (EKF)"),
    (Supervisor, "tick", "supervisor tick"),
    (Mission, "step", "mission step"),
    (Firmware, "write_report", "report"),
]


def timed(fn: Callable[..., Any], label: str, spent: Counter[str]) -> Callable[..., Any]:
    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        began = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            spent[label] += time.perf_counter() - began

    return wrapper


@contextlib.contextmanager
def timers(spent: Counter[str]) -> Iterator[None]:
    with contextlib.ExitStack() as stack:
        for owner, name, label in TIMED:
            stack.enter_context(
                mock.patch.object(owner, name, timed(getattr(owner, name), label, spent))
            )
        yield


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--map", default=str(BUNDLED_MAP))
    parser.add_argument("--target-at", type=parse_target_at, default="north_bay")
    parser.add_argument("--start", type=parse_start, default=None)
    parser.add_argument("--sim-s", type=float, default=60.0)
    args = parser.parse_args()
    spent: Counter[str] = Counter()
    with timers(spent), tempfile.TemporaryDirectory(prefix="time-shares-") as out:
        sim_s, wall, _ = lockstep_mission(
            args.map, args.target_at, args.sim_s, Path(out), start=args.start
        )
    print(f"{args.map}: {sim_s:.1f} s simulated in {wall:.1f} s (RTF {sim_s / wall:.2f})")
    for _, _, label in TIMED:
        print(f"{label}: {spent[label]:.2f} s ({100 * spent[label] / wall:.0f} %)")


if __name__ == "__main__":
    main()
