"""ViT-B-32 (the paper's model) with random weights: torch vs ONNX Runtime agreement per tile.

Slow (a 600 MB checkpoint and two exports): run by ``make test``, skipped by
``-m "not slow"``. Random weights stand in for the real ones, which cannot be
downloaded here; the architecture and every code path are the real ones.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hal.tiles import Slicer
from hal.types import Frame
from rover_fw.middleware.prompts import load_database
from rover_fw.perception.encoders.ort_backend import OrtEncoder

pytestmark = pytest.mark.slow
pytest.importorskip("open_clip")

from rover_fw.perception.encoders.export import export_model  # noqa: E402
from rover_fw.perception.encoders.random_weights import make_random_checkpoint  # noqa: E402
from rover_fw.perception.encoders.torch_backend import TorchEncoder  # noqa: E402


def camera_frame(seed: int = 0) -> np.ndarray:
    """A 640x480 frame with structure at several scales (floor gradient, blobs, edges)."""
    import cv2

    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:480, 0:640].astype(np.float32)
    img = np.stack([60 + 0.3 * yy + 40 * np.sin(xx / (20 + 9 * c)) for c in range(3)], -1)
    for _ in range(12):
        x, y, r = rng.integers(0, 640), rng.integers(0, 480), rng.integers(10, 80)
        cv2.circle(img, (int(x), int(y)), int(r), rng.uniform(0, 255, 3).tolist(), -1)
    img += cv2.GaussianBlur(rng.normal(0, 25, img.shape).astype(np.float32), (0, 0), 1.5)
    return np.clip(img, 0, 255).astype(np.uint8)


@pytest.fixture(scope="module")
def vitb32(tmp_path_factory: pytest.TempPathFactory) -> tuple[TorchEncoder, Path]:
    root = tmp_path_factory.mktemp("vitb32")
    weights = make_random_checkpoint("ViT-B-32", root / "vit-b-32-random.pt", seed=0)
    torch_enc = TorchEncoder("ViT-B-32", weights=str(weights), device="cpu")
    export_model("ViT-B-32", root / "onnx", weights=str(weights))
    weights.unlink()  # 600 MB: not needed past this point
    return torch_enc, root / "onnx"


def test_vitb32_ort_fp32_and_int8_agree_with_torch_per_tile(vitb32) -> None:
    torch_enc, onnx_dir = vitb32
    slicer = Slicer(spec=torch_enc.input_spec)
    ref_tiles, fp32_cos, int8_cos = [], [], []
    fp32 = OrtEncoder(onnx_dir, model="ViT-B-32", precision="fp32", device="cpu")
    int8 = OrtEncoder(onnx_dir, model="ViT-B-32", precision="int8", device="cpu")
    assert fp32.model_id == torch_enc.model_id and fp32.embed_dim == 512
    for seed in range(4):
        batch = slicer.slice(Frame(camera_frame(seed), 0.0)).batch
        ref = torch_enc.encode_images(batch)
        ref_tiles.append(ref)
        fp32_cos.append((fp32.encode_images(batch) * ref).sum(axis=1))
        int8_cos.append((int8.encode_images(batch) * ref).sum(axis=1))
    fp32_cos, int8_cos = np.concatenate(fp32_cos), np.concatenate(int8_cos)
    assert fp32_cos.shape == (24,)
    print(
        f"ViT-B-32 per-tile cos: fp32 min {fp32_cos.min():.6f}, "
        f"int8 min {int8_cos.min():.6f} mean {int8_cos.mean():.6f}"
    )
    assert fp32_cos.min() >= 0.9999, fp32_cos
    assert int8_cos.min() >= 0.999, int8_cos
    # the tiles really differ, so agreement is not the trivial "all embeddings alike"
    ref = np.concatenate(ref_tiles)
    assert (ref @ ref.T)[np.triu_indices(24, 1)].min() < 0.999


def test_vitb32_text_towers_agree_with_torch(vitb32) -> None:
    torch_enc, onnx_dir = vitb32
    prompts = list(load_database("builtin:navigability").prompts[:32])
    ref = torch_enc.encode_texts(prompts)
    fp32 = OrtEncoder(onnx_dir, model="ViT-B-32", device="cpu").encode_texts(prompts)
    assert (fp32 * ref).sum(axis=1).min() >= 0.9999
