"""``rover-fw bench`` without a suite: the paper's performance table on this machine.

Sequential and concurrent pipelines x every encoder backend and precision present
(torch fp32 where a checkpoint and torch exist; ONNX Runtime and OpenVINO variants of
the export), in one run, with the agreement of each against torch fp32, what
``pipeline.encoder: auto`` picks here, the simulator's step and render times and the
peak RSS of a running ``rover-fw sim`` mission (a child process, measured from outside).
Without ``--weights`` a random-weight checkpoint of ``--model`` and its export are built
once under ``--work`` (no CLIP weights can be downloaded here; the cost is the real one).
"""

from __future__ import annotations

import argparse
import json
import logging
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from rover_fw.config import RoverConfig, load_config
from rover_fw.config.schema import Pipeline
from rover_fw.perception.encoders import EncoderError, build_encoder
from rover_fw.perception.encoders.auto import (
    AutoChoice,
    Candidate,
    fixed,
    measure,
    pick,
    pool_for,
    save_choice,
)
from rover_fw.perception.encoders.probe import REFERENCE_FILE, load_reference
from rover_fw.runtime.clip_source import PerceptionFrontend
from rover_fw.runtime.perf import Header, Table, run_rows

log = logging.getLogger(__name__)

BUNDLED_MAP = Path(__file__).resolve().parents[1] / "assets/maps/aws_small_warehouse/map.yaml"
TARGET = "a brown teddy bear"


def artefacts(args: argparse.Namespace) -> tuple[Path, Path | None]:
    """The export directory and the torch checkpoint (None when there is none)."""
    if args.weights:
        return Path(args.weights).expanduser(), (
            Path(args.checkpoint).expanduser() if args.checkpoint else None
        )
    from rover_fw.perception.encoders.export import export_model
    from rover_fw.perception.encoders.random_weights import make_random_checkpoint

    root = Path(args.work).expanduser() / f"{args.model}-random"
    checkpoint, export = root / "random.pt", root / "export"
    if not checkpoint.is_file():
        print(f"building a random-weight {args.model} checkpoint in {root}", file=sys.stderr)
        make_random_checkpoint(args.model, checkpoint, seed=0)
    if not (export / REFERENCE_FILE).is_file():
        print(f"exporting it to {export} (once; a few minutes)", file=sys.stderr)
        export_model(args.model, export, weights=str(checkpoint))
    return export, checkpoint


def _pool(
    config: RoverConfig, export: Path, checkpoint: Path | None, only: str | None
) -> list[tuple[Candidate, Pipeline]]:
    """(candidate, pipeline) of every row: torch first (the baseline), then auto's candidates."""
    auto = _auto_pipeline(config.pipeline.model_copy(update={"weights": str(export)}))
    pool = [(c, fixed(auto, c)) for c in pool_for(auto)]
    if checkpoint is not None:
        torch_pipe = auto.model_copy(update={"encoder": "torch", "weights": str(checkpoint)})
        pool = [(c, fixed(torch_pipe, c)) for c in pool_for(torch_pipe)] + pool
    if only:
        wanted = {b.strip() for b in only.split(",")}
        pool = [(c, p) for c, p in pool if c.backend in wanted or c.label in wanted]
    return pool


def measure_rows(
    config: RoverConfig, table: Table, export: Path, checkpoint: Path | None, args
) -> AutoChoice | None:
    """Every row, one encoder at a time (built, checked, run in both modes, freed)."""
    reference = load_reference(export / REFERENCE_FILE)
    tiles = config.pipeline.grid_rows * config.pipeline.grid_cols
    trials = []
    for candidate, pipe in _pool(config, export, checkpoint, args.encoders):
        cfg = config.model_copy(update={"pipeline": pipe})
        try:
            encoder = build_encoder(pipe)
        except EncoderError as exc:
            print(f"skipping {candidate.label}: {exc}", file=sys.stderr)
            continue
        (trial,) = measure([candidate], lambda _c, e=encoder: e, reference, tiles)
        if candidate.backend != "torch":
            trials.append(trial)
        front = PerceptionFrontend.from_config(cfg, TARGET, encoder=encoder)
        print(f"measuring {candidate.label}", file=sys.stderr, flush=True)
        table.rows += run_rows(
            cfg,
            front,
            label=candidate.label,
            agreement=trial.agreement,
            decisions=args.frames,
            repeat=args.repeat,
        )
        del front, encoder
    if not trials:
        return None
    choice = AutoChoice(
        pick(trials, config.pipeline.min_agreement),
        trials,
        "torch fp32 (export probe)",
        config.pipeline.min_agreement,
    )
    return choice


def sim_timings(config: RoverConfig) -> dict[str, str]:
    """World step and render times on the bundled warehouse (the sim's own cost per tick)."""
    from sim_hal.world import RenderBackendError, World

    try:
        world = World.from_map(BUNDLED_MAP, config)
    except RenderBackendError as exc:
        return {"sim render": f"unavailable: {exc}"}
    try:
        start = world.places["start"]
        world.set_robot_pose(start.x, start.y, start.yaw or 0.0)
        world.render(640, 480)  # first render compiles shaders / allocates buffers
        steps = _timed(lambda: world.step(config.sim.time_step_s, vx=0.5, yaw_rate=0.3), 200)
        renders = _timed(lambda: world.render(640, 480), 20)
        return {
            "sim step (world.step, one time_step_s)": f"{steps:.2f} ms median",
            f"sim render 640x480 ({world.backend})": f"{renders:.1f} ms median",
        }
    finally:
        world.close()


def _timed(fn, n: int) -> float:
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times) * 1e3)


def mission_rss(config_path: Path, seconds: float, out: Path) -> dict[str, str]:
    """Peak RSS of a ``rover-fw sim`` CLIP mission, sampled from /proc every 0.2 s."""
    cmd = [
        sys.executable,
        "-c",
        "import sys; from rover_fw.cli import main; sys.exit(main(sys.argv[1:]))",
        "--log-level",
        "WARNING",
        "sim",
        "--map",
        str(BUNDLED_MAP),
        "--target",
        TARGET,
        "--perception",
        "clip",
        "--config",
        str(config_path),
        "--timeout",
        str(seconds),
        "--out",
        str(out),
        "--no-gcs",
    ]
    peak = 0
    with subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE) as child:
        status = Path(f"/proc/{child.pid}/status")
        while child.poll() is None:
            try:
                for line in status.read_text().splitlines():
                    if line.startswith("VmRSS:"):
                        peak = max(peak, int(line.split()[1]))
            except OSError:
                break
            time.sleep(0.2)
        err = child.stderr.read().decode(errors="replace") if child.stderr else ""
    result = {"mission peak RSS (rover-fw sim, CLIP)": f"{peak / 1024:.0f} MiB"}
    summary = out / "summary.json"
    if summary.is_file():
        s = json.loads(summary.read_text())
        result["mission decision delay p50 (sim, renderer on the same cores)"] = (
            f"{1000 * s['decision_delay_p50_s']:.0f} ms"
        )
        result["mission decisions/s (sim)"] = f"{s['decisions_per_s']:.2f}"
        result["mission encoder"] = s.get("extra", {}).get("encoder", "?")
    elif child.returncode:
        result["mission"] = f"failed (exit {child.returncode}): {err.strip()[-300:]}"
    return result


def run(args: argparse.Namespace) -> int:
    config = load_config(args.config) if args.config else RoverConfig()
    export, checkpoint = artefacts(args)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        # prompts encoded once into the work folder, shared by every row (and the mission)
        prompts = config.prompts.model_copy(
            update={"cache_dir": str(Path(args.work).expanduser() / "text-cache")}
        )
        pipe = config.pipeline.model_copy(update={"weights": str(export), "perception": "clip"})
        config = config.model_copy(update={"prompts": prompts, "pipeline": pipe})
        command = "rover-fw bench " + " ".join(shlex.quote(a) for a in sys.argv[2:])
        table = Table(Header.here(config, command.strip()))
        choice = measure_rows(config, table, export, checkpoint, args)
        if choice is not None:
            table.auto = choice.summary().removeprefix("chosen by auto: ")
            save_choice(_auto_pipeline(config.pipeline), choice)
        table.extra.update(sim_timings(config))
        if args.mission_s > 0:
            mission_cfg = Path(tmp) / "mission.yaml"
            mission_cfg.write_text(_mission_yaml(config), encoding="utf-8")
            table.extra.update(mission_rss(mission_cfg, args.mission_s, out / "mission"))
    (out / "perf.md").write_text(table.markdown(), encoding="utf-8")
    (out / "perf.json").write_text(table.to_json(), encoding="utf-8")
    print(table.markdown(), end="")
    print(f"\nwritten: {out / 'perf.md'}, {out / 'perf.json'}", file=sys.stderr)
    return 0


def _auto_pipeline(pipe: Pipeline) -> Pipeline:
    return pipe.model_copy(update={"encoder": "auto", "precision": "auto"})


def _mission_yaml(config: RoverConfig) -> str:
    """The bench's config for the mission child: encoder auto, the choice already cached."""
    data = config.model_dump(mode="json")
    data["pipeline"] = _auto_pipeline(config.pipeline).model_dump(mode="json")
    return yaml.safe_dump(data)
