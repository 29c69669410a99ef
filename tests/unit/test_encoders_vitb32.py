"""ViT-B-32 (the paper's model) with random weights: every backend's agreement with torch per tile.

Slow (a 600 MB checkpoint and an export of every variant): run by ``make test``,
skipped by ``-m "not slow"``. Random weights stand in for the real ones, which cannot
be downloaded here; the architecture and every code path are the real ones. The 24
tiles are the agreement probe ``pipeline.encoder: auto`` checks a variant on
(``rover_fw/perception/encoders/probe.py``); ``-s`` prints the figures docs/perception.md
quotes.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from rover_fw.middleware.prompts import load_database
from rover_fw.perception.encoders.cpu import cpu_info
from rover_fw.perception.encoders.ort_backend import OrtEncoder
from rover_fw.perception.encoders.probe import (
    REFERENCE_FILE,
    load_reference,
    min_cosine,
    probe_batches,
)

pytestmark = pytest.mark.slow
pytest.importorskip("open_clip")

from rover_fw.perception.encoders.export import export_model  # noqa: E402
from rover_fw.perception.encoders.random_weights import make_random_checkpoint  # noqa: E402
from rover_fw.perception.encoders.torch_backend import TorchEncoder  # noqa: E402

FEATURES = set(cpu_info().features)
VNNI = not cpu_info().int8_dot.startswith("none")
NO_VNNI = pytest.mark.skipif(
    not VNNI,
    reason="static int8 with 8-bit weights saturates AVX2's 16-bit u8 x s8 sums; without "
    "VNNI/AMX its agreement is not promised (auto measures it and refuses it below 0.999)",
)
NO_BF16 = pytest.mark.skipif(
    not {"amx_bf16", "avx512_bf16"} & FEATURES, reason="bf16 needs AMX or AVX512-BF16"
)
NO_OPENVINO = pytest.mark.skipif(
    importlib.util.find_spec("openvino") is None, reason="openvino not installed"
)


@pytest.fixture(scope="module")
def vitb32(tmp_path_factory: pytest.TempPathFactory) -> tuple[TorchEncoder, Path]:
    root = tmp_path_factory.mktemp("vitb32")
    weights = make_random_checkpoint("ViT-B-32", root / "vit-b-32-random.pt", seed=0)
    torch_enc = TorchEncoder("ViT-B-32", weights=str(weights), device="cpu")
    export_model("ViT-B-32", root / "onnx", weights=str(weights))
    weights.unlink()  # 600 MB: not needed past this point
    return torch_enc, root / "onnx"


@pytest.fixture(scope="module")
def reference(vitb32) -> np.ndarray:
    torch_enc, _ = vitb32
    ref = np.concatenate([torch_enc.encode_images(b) for b in probe_batches(torch_enc.input_spec)])
    # the tiles really differ, so agreement is not the trivial "all embeddings alike"
    assert (ref @ ref.T)[np.triu_indices(24, 1)].min() < 0.999
    return ref


def test_the_export_stores_torch_embeddings_of_the_24_probe_tiles(vitb32, reference) -> None:
    stored = load_reference(vitb32[1] / REFERENCE_FILE)
    assert stored is not None and stored.shape == (24, 512)
    assert min_cosine(stored, reference) >= 0.99999


@pytest.mark.parametrize(
    ("backend", "precision"),
    [
        ("onnx", "fp32"),
        ("onnx", "int8"),
        pytest.param("onnx", "int8-static", marks=NO_VNNI),
        ("onnx", "fp16"),
        pytest.param("openvino", "fp32", marks=NO_OPENVINO),
        pytest.param("openvino", "bf16", marks=[NO_OPENVINO, NO_BF16]),
        pytest.param("openvino", "int8-static", marks=[NO_OPENVINO, NO_VNNI]),
    ],
)
def test_vitb32_backend_agrees_with_torch_per_tile(vitb32, reference, backend, precision) -> None:
    torch_enc, onnx_dir = vitb32
    if backend == "onnx":
        enc = OrtEncoder(onnx_dir, model="ViT-B-32", precision=precision, device="cpu")
    else:
        from rover_fw.perception.encoders.ov_backend import OpenVinoEncoder

        enc = OpenVinoEncoder(onnx_dir, model="ViT-B-32", precision=precision)
    assert enc.model_id == torch_enc.model_id and enc.embed_dim == 512
    got = np.concatenate([enc.encode_images(b) for b in probe_batches(enc.input_spec)])
    cos = (got * reference).sum(axis=1)
    assert cos.shape == (24,)
    print(f"ViT-B-32 {backend} {precision}: min cos {cos.min():.6f}, mean {cos.mean():.6f}")
    assert cos.min() >= (0.9999 if precision == "fp32" else 0.999), cos


def test_vitb32_text_towers_agree_with_torch(vitb32) -> None:
    torch_enc, onnx_dir = vitb32
    prompts = list(load_database("builtin:navigability").prompts[:32])
    ref = torch_enc.encode_texts(prompts)
    fp32 = OrtEncoder(onnx_dir, model="ViT-B-32", device="cpu").encode_texts(prompts)
    assert (fp32 * ref).sum(axis=1).min() >= 0.9999
