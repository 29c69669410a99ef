"""Pipeline benchmark: concurrent (newest wins) against sequential, side by side.

The full CLIP path with ViT-B-32 (random weights, ONNX Runtime fp32) on 640x480
frames from a 30 fps source, and a real mission deciding on each perception. Each
round delivers ``DECISIONS`` decisions; decisions per second = DECISIONS / round time.
Run with ``rover-fw bench pipeline`` (or ``make bench``).
"""

from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np
import pytest

from drivers.clock import SystemClock
from hal.types import Frame
from rover_fw.config import load_config_text
from rover_fw.runtime.pipeline import Pipeline, Stage
from statemachine import Mission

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
        f"pipeline: {{encoder: onnx, model: ViT-B-32, weights: '{root / 'onnx'}', device: cpu}}\n"
        f"prompts: {{cache_dir: '{Path(root) / 'cache'}', target_text: 'a brown teddy bear'}}\n"
    )


def _camera(period: float = 1 / 30):
    rng = np.random.default_rng(0)
    image = rng.integers(0, 256, (480, 640, 3), dtype=np.uint8)
    seq = iter(range(10**9))

    def read(timeout: float) -> Frame:
        time.sleep(period)
        return Frame(image, stamp=time.monotonic(), seq=next(seq))

    return read


def _deliver(config, front: PerceptionFrontend, mode: str, delays: list[float]) -> float:
    """Wall seconds until DECISIONS decisions came out; their delays go to ``delays``."""
    mission = Mission(config)
    first = len(delays)
    mission.start(now=0.0)
    done = threading.Event()

    def decide(perception):
        return mission.step(perception, None, None, halted=False, now=perception.stamp)

    def sink(command, packet) -> None:
        delays.append(time.monotonic() - packet.stamp)
        if len(delays) - first >= DECISIONS:
            done.set()

    pipe = Pipeline(
        _camera(),
        [
            Stage("preprocess", front.preprocess),
            Stage("inference", front.infer),
            Stage("correlation", front.correlate),
            Stage("decision", decide),
        ],
        sink,
        SystemClock(),
        mode,  # type: ignore[arg-type]
    )
    t0 = time.monotonic()
    with pipe:
        assert done.wait(120), "pipeline delivered too few decisions"
    return time.monotonic() - t0


@pytest.mark.parametrize("threads", [None, 1], ids=["threads-default", "threads-1"])
@pytest.mark.parametrize("mode", ["sequential", "concurrent"])
def test_pipeline_decisions(benchmark, frontend_config, mode: str, threads: int | None) -> None:
    benchmark.group = "pipeline: 6 decisions, ViT-B-32 ORT fp32, 640x480 @ 30 fps source"
    pipe = frontend_config.pipeline.model_copy(update={"encoder_threads": threads})
    config = frontend_config.model_copy(update={"pipeline": pipe})
    front = PerceptionFrontend.from_config(config, "a brown teddy bear")
    delays: list[float] = []
    benchmark.pedantic(_deliver, args=(frontend_config, front, mode, delays), **ROUNDS)
    benchmark.extra_info["decision_delay_p50_ms"] = round(1000 * float(np.median(delays)), 1)
