"""How fast does an oracle mission run with one setting of the sim against another?

``python -m tests.measure.oracle_rtf [--map MAP] [--target-at PLACE|X,Y]
[--start PLACE|X,Y[,YAW_DEG]] [--sim-s S] [--repeat N]
[--compare render|culling|worker|latency] [--out DIR]`` runs the same lockstep mission
(oracle perception, the default config) for ``S`` simulated seconds, alternating two
settings ``N`` times each: ``render``, the oracle's render (``sim.oracle.render_*``:
160 x 120 TinyRenderer, the default) against the camera's own (640 x 480 on
``sim.render_backend``, as before); ``culling``, the walls culled per view
(``sim.wall_chunk_m``, whatever the map's wall boxes) against every wall drawn;
``worker``, the render worker (``sim.render_worker``) against the render in process;
``latency``, frames delivered 0.1 s after they are taken (``sim.camera_latency_s``)
against at once (the missions differ: a measure of speed only). It prints the real-time
factor (simulated / wall seconds, the world's start-up included) of each run, where each
run ended, and the ratio of the medians. The bear stands out of sight (``north_bay`` by
default) so every run lasts the whole ``S``. Side by side in one run: the host's load
hits both alike.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

from rover_fw.cli.bench_table import BUNDLED_MAP
from rover_fw.cli.sim_cmd import parse_start, parse_target_at
from rover_fw.config.schema import RoverConfig
from rover_fw.eval.firmware_trial import DEFAULT_TARGET
from rover_fw.eval.sim_mission import run_sim_mission
from sim_hal.settings import OracleSettings, Sim

ORACLE = OracleSettings()
CHUNK_M = Sim().wall_chunk_m
LATENCY_S = 0.1
#: --compare: two ``sim`` sections over the default one, the default setting first.
COMPARISONS: dict[str, dict[str, dict]] = {
    "render": {
        f"oracle {ORACLE.render_width}x{ORACLE.render_height} {ORACLE.render_backend}": {},
        "camera 640x480 auto": {
            "oracle": {"render_width": 640, "render_height": 480, "render_backend": "auto"}
        },
    },
    "culling": {
        f"walls culled ({CHUNK_M:g} m chunks)": {"cull_min_wall_boxes": 0},
        "every wall drawn": {"wall_chunk_m": 0.0},
    },
    "worker": {
        "render worker": {"render_worker": True},
        "render in process": {"render_worker": False},
    },
    "latency": {
        f"camera latency {LATENCY_S:g} s": {"camera_latency_s": LATENCY_S},
        "no camera latency": {"camera_latency_s": 0.0},
    },
}


def lockstep_mission(
    map_path: str | Path,
    target_at: Sequence[float] | str,
    sim_s: float,
    out: Path,
    *,
    sim: dict | None = None,
    start: Sequence[float] | str | None = None,
) -> tuple[float, float, tuple[float, float, float]]:
    """(simulated, wall) seconds and the final pose of one lockstep oracle mission of at
    most ``sim_s`` simulated seconds (the default config, ``sim`` over its sim section;
    the world's start-up and the report included in the wall time)."""
    config = RoverConfig.model_validate(
        {
            "sim": {"mode": "lockstep", **(sim or {})},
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
    wall = time.perf_counter() - began
    _, x, y, yaw = summary.trajectory[-1]
    return summary.duration_s, wall, (x, y, yaw)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--map", default=str(BUNDLED_MAP))
    parser.add_argument("--target-at", type=parse_target_at, default="north_bay")
    parser.add_argument("--start", type=parse_start, default=None)
    parser.add_argument("--sim-s", type=float, default=60.0)
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--compare", choices=sorted(COMPARISONS), default="render")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="oracle-rtf-"))
    settings = COMPARISONS[args.compare]
    rtf: dict[str, list[float]] = {name: [] for name in settings}
    for k in range(args.repeat):
        for name, sim in settings.items():
            simulated, wall, pose = lockstep_mission(
                args.map, args.target_at, args.sim_s, out / f"{k}-{name}", sim=sim, start=args.start
            )
            rtf[name].append(simulated / wall)
            where = ", ".join(f"{v:.4f}" for v in pose)
            print(f"run {k}: {name}: RTF {simulated / wall:.2f}, ended at ({where})", flush=True)
    medians = {name: statistics.median(values) for name, values in rtf.items()}
    first, second = medians.values()
    print(f"median RTF: {', '.join(f'{n} {m:.2f}' for n, m in medians.items())}")
    print(f"{' / '.join(medians)}: {first / second:.2f}x")


if __name__ == "__main__":
    main()
