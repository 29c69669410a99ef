"""How fast does an oracle mission run with the small render against the full one?

``python -m tests.measure.oracle_rtf [--map MAP] [--target-at PLACE] [--sim-s S]
[--repeat N] [--out DIR]`` runs the same lockstep mission (oracle perception, the
default config) for ``S`` simulated seconds, alternating the oracle's render
(``sim.oracle.render_*``: 160 x 120 TinyRenderer, the default) with the camera's own
(640 x 480 on ``sim.render_backend``, as before), ``N`` times each, and prints the
real-time factor (simulated / wall seconds, the world's start-up included) of each run and the
ratio of the medians. The bear stands out of sight (``north_bay`` by default) so every
run lasts the whole ``S``. Side by side in one run: the host's load hits both alike.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

from rover_fw.cli.bench_table import BUNDLED_MAP
from rover_fw.config.schema import RoverConfig
from rover_fw.eval.firmware_trial import DEFAULT_TARGET
from rover_fw.eval.sim_mission import run_sim_mission
from sim_hal.settings import OracleSettings

ORACLE = OracleSettings()
RENDERS = {
    f"oracle {ORACLE.render_width}x{ORACLE.render_height} {ORACLE.render_backend}": {},
    "camera 640x480 auto": {"render_width": 640, "render_height": 480, "render_backend": "auto"},
}


def lockstep_mission(
    map_path: str | Path,
    target_at: Sequence[float] | str,
    sim_s: float,
    out: Path,
    *,
    render: dict | None = None,
    start: Sequence[float] | str | None = None,
) -> tuple[float, float]:
    """(simulated, wall) seconds of one lockstep oracle mission of at most ``sim_s``
    simulated seconds (the default config, ``render`` over ``sim.oracle``; the world's
    start-up and the report included in the wall time)."""
    config = RoverConfig.model_validate(
        {
            "sim": {"mode": "lockstep", "oracle": render or {}},
            "pipeline": {"perception": "oracle"},
            "live_view": {"enabled": False},
            "limits": {"time_limit_s": sim_s},
        }
    )
    began = time.perf_counter()
    summary = run_sim_mission(
        config,
        map_path,
        target=DEFAULT_TARGET,
        out_dir=out,
        timeout_s=1e9,
        start=start,
        target_at=target_at,
    ).summary
    return summary.duration_s, time.perf_counter() - began


def run_one(map_path: str, target_at: str, sim_s: float, render: dict, out: Path) -> float:
    """Real-time factor of one mission of ``sim_s`` simulated seconds."""
    simulated, wall = lockstep_mission(map_path, target_at, sim_s, out, render=render)
    return simulated / wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--map", default=str(BUNDLED_MAP))
    parser.add_argument("--target-at", default="north_bay")
    parser.add_argument("--sim-s", type=float, default=60.0)
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="oracle-rtf-"))
    rtf: dict[str, list[float]] = {name: [] for name in RENDERS}
    for k in range(args.repeat):
        for name, render in RENDERS.items():
            factor = run_one(args.map, args.target_at, args.sim_s, render, out / f"{k}-{name}")
            rtf[name].append(factor)
            print(f"run {k}: {name}: RTF {factor:.2f}", flush=True)
    medians = {name: statistics.median(values) for name, values in rtf.items()}
    small, full = medians.values()
    print(f"median RTF: {', '.join(f'{n} {m:.2f}' for n, m in medians.items())}")
    print(f"small render / full render: {small / full:.2f}x")


if __name__ == "__main__":
    main()
