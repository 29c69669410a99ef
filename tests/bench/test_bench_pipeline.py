"""Pipeline benchmark: concurrent (newest wins) against sequential, side by side.

The full CLIP path with ViT-B-32 (random weights, the encoder ``pipeline.encoder: auto``
picks on this machine) on 640x480 frames from a 30 fps synthetic camera, and a real
mission deciding on each perception (``rover_fw.runtime.perf.collect``, the run behind
each row of ``rover-fw bench``). Each round is one run: ``DECISIONS`` decisions plus
the run's two warm-up ones. Run with ``rover-fw bench pipeline`` (or ``make bench``);
``rover-fw bench`` (no suite) gives every backend, stage times and throughput.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rover_fw.config import load_config_text
from rover_fw.runtime.perf import collect

pytest.importorskip("open_clip")

from rover_fw.perception.encoders.export import export_model
from rover_fw.perception.encoders.random_weights import make_random_checkpoint
from rover_fw.runtime.clip_source import PerceptionFrontend

DECISIONS = 6
ROUNDS = {"rounds": 3, "warmup_rounds": 1, "iterations": 1}


@pytest.fixture(scope="module")
def frontend_config(tmp_path_factory: pytest.TempPathFactory):
    root = tmp_path_factory.mktemp("bench-pipeline")
    weights = make_random_checkpoint("ViT-B-32", root / "random.pt", seed=0)
    export_model("ViT-B-32", root / "onnx", weights=str(weights))
    weights.unlink()
    return load_config_text(
        f"pipeline: {{model: ViT-B-32, weights: '{root / 'onnx'}', device: cpu, "
        f"auto_cache: '{root / 'choice.json'}'}}\n"
        f"prompts: {{cache_dir: '{Path(root) / 'cache'}', target_text: 'a brown teddy bear'}}\n"
    )


@pytest.mark.parametrize("threads", [None, 1], ids=["threads-default", "threads-1"])
@pytest.mark.parametrize("mode", ["sequential", "concurrent"])
def test_pipeline_decisions(benchmark, frontend_config, mode: str, threads: int | None) -> None:
    pipe = frontend_config.pipeline.model_copy(update={"encoder_threads": threads})
    config = frontend_config.model_copy(update={"pipeline": pipe})
    front = PerceptionFrontend.from_config(config, "a brown teddy bear")
    benchmark.group = "pipeline: 6 decisions, ViT-B-32 (auto), 640x480 @ 30 fps camera"
    benchmark.extra_info["encoder"] = front.encoder.describe()
    runs = []
    benchmark.pedantic(lambda: runs.append(collect(config, front, mode, DECISIONS)), **ROUNDS)
    delays = [t - p.stamp for r in runs for p, t in zip(r.packets, r.done_at, strict=True)]
    benchmark.extra_info["decision_delay_p50_ms"] = round(1000 * float(np.median(delays)), 1)
