"""Perception benchmarks: ViT-B-32 encoders (torch, ONNX Runtime, OpenVINO variants), middlewares.

Run with ``rover-fw bench perception`` (or ``make bench``). ViT-B-32 with random
weights stands in for the trained model (same architecture, same cost); the
checkpoint and the ONNX export live in pytest's tmp dirs only.
"""

from __future__ import annotations

import numpy as np
import pytest

from hal.perception import Embedded
from hal.tiles import Slicer
from hal.types import Frame
from rover_fw.middleware.contrast import ContrastMiddleware
from rover_fw.middleware.familiarity import FamiliarityMiddleware, FamiliaritySettings
from rover_fw.middleware.prompts import load_database, target_database
from rover_fw.perception.encoders.ort_backend import OrtEncoder
from rover_fw.perception.text_cache import TextEmbeddingCache

pytest.importorskip("open_clip")

from rover_fw.perception.encoders.export import export_model
from rover_fw.perception.encoders.random_weights import make_random_checkpoint
from rover_fw.perception.encoders.torch_backend import TorchEncoder

MODEL = "ViT-B-32"
ROUNDS = {"rounds": 10, "warmup_rounds": 2, "iterations": 1}


@pytest.fixture(scope="module")
def artefacts(tmp_path_factory: pytest.TempPathFactory) -> dict[str, object]:
    root = tmp_path_factory.mktemp("bench-vitb32")
    weights = make_random_checkpoint(MODEL, root / "random.pt", seed=0)
    torch_enc = TorchEncoder(MODEL, weights=str(weights), device="cpu")
    export_model(MODEL, root / "onnx", weights=str(weights))
    weights.unlink()
    return {"torch": torch_enc, "onnx": root / "onnx"}


@pytest.fixture(scope="module")
def frame() -> Frame:
    rng = np.random.default_rng(0)
    return Frame(rng.integers(0, 256, (480, 640, 3), dtype=np.uint8), stamp=0.0)


@pytest.fixture(scope="module")
def batch(frame: Frame) -> np.ndarray:
    return Slicer().slice(frame).batch


@pytest.fixture(scope="module")
def embedded(artefacts, batch) -> Embedded:
    vectors = artefacts["torch"].encode_images(batch)
    return Embedded(vectors, np.full(6, 30.0, np.float32), 2, 3, stamp=1.0)


@pytest.mark.parametrize("threads", [None, 1])
def test_torch_fp32_6_tiles(benchmark, artefacts, batch, threads: int | None) -> None:
    import torch

    default = torch.get_num_threads()
    torch.set_num_threads(threads or default)
    benchmark.name = f"torch_fp32_6_tiles ({threads or default} threads)"
    try:
        out = benchmark.pedantic(artefacts["torch"].encode_images, args=(batch,), **ROUNDS)
    finally:
        torch.set_num_threads(default)
    assert out.shape == (6, 512)


@pytest.mark.parametrize("threads", [None, 1])
@pytest.mark.parametrize("precision", ["fp32", "int8", "int8-static"])
def test_ort_6_tiles(benchmark, artefacts, batch, precision: str, threads: int | None) -> None:
    enc = OrtEncoder(
        artefacts["onnx"], model=MODEL, precision=precision, device="cpu", threads=threads
    )
    benchmark.name = f"ort_{precision}_6_tiles ({threads or 'default'} threads)"
    out = benchmark.pedantic(enc.encode_images, args=(batch,), **ROUNDS)
    assert out.shape == (6, 512)


@pytest.mark.parametrize("precision", ["fp32", "bf16", "int8-static"])
def test_openvino_6_tiles(benchmark, artefacts, batch, precision: str) -> None:
    pytest.importorskip("openvino")
    from rover_fw.perception.encoders.base import EncoderError
    from rover_fw.perception.encoders.ov_backend import OpenVinoEncoder

    try:
        enc = OpenVinoEncoder(artefacts["onnx"], model=MODEL, precision=precision)
    except EncoderError as exc:  # bf16 on a CPU without it
        pytest.skip(str(exc))
    benchmark.name = f"openvino_{precision}_6_tiles (default threads)"
    out = benchmark.pedantic(enc.encode_images, args=(batch,), **ROUNDS)
    assert out.shape == (6, 512)


def test_ort_fp32_text_navigability_prompts(benchmark, artefacts) -> None:
    enc = OrtEncoder(artefacts["onnx"], model=MODEL, device="cpu")
    prompts = list(load_database("builtin:navigability").prompts)
    benchmark.name = f"ort_fp32_text_{len(prompts)}_prompts (cold start, cached after)"
    out = benchmark.pedantic(enc.encode_texts, args=(prompts,), rounds=3, warmup_rounds=0)
    assert out.shape == (len(prompts), 512)


def _contrast(artefacts, database) -> ContrastMiddleware:
    enc = OrtEncoder(artefacts["onnx"], model=MODEL, device="cpu")
    return ContrastMiddleware.build(database, enc, TextEmbeddingCache(None))


def test_navigability_middleware(benchmark, artefacts, embedded) -> None:
    mw = _contrast(artefacts, load_database("builtin:navigability"))
    assert benchmark(mw.score, embedded).shape == (2, 3)


def test_target_middleware(benchmark, artefacts, embedded) -> None:
    mw = _contrast(artefacts, target_database("a brown teddy bear"))
    assert benchmark(mw.score, embedded).shape == (2, 3)


def test_familiarity_middleware_512_places(benchmark, embedded) -> None:
    rng = np.random.default_rng(1)
    mem = FamiliarityMiddleware(512, FamiliaritySettings(capacity=512, half_life_s=300.0))
    for t in range(86):  # fill the memory to capacity with distinct places
        vectors = rng.normal(size=(6, 512)).astype(np.float32)
        vectors /= np.linalg.norm(vectors, axis=1, keepdims=True)
        mem.score(Embedded(vectors, np.full(6, 30.0, np.float32), 2, 3, float(t)))
    assert mem.size == 512
    now = iter(range(100, 10**9))

    def step() -> np.ndarray:
        frame = Embedded(embedded.embeddings, embedded.std, 2, 3, float(next(now)))
        return mem.score(frame)

    assert benchmark(step).shape == (2, 3)
