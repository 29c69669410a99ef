"""``rover-fw model export``: open_clip towers -> ONNX (fp32 and dynamic int8) + tokenizer.

The export directory is what an ONNX Runtime rover loads (``pipeline.weights``):

- ``visual.onnx`` / ``text.onnx``: fp32 towers returning unit embeddings,
  dynamic batch axis (TorchScript-based exporter, opset 17);
- ``visual.int8.onnx`` / ``text.int8.onnx``: ``onnxruntime.quantization.quantize_dynamic``
  of the MatMul/Gemm weights only (``MatMulConstBOnly``: activation x activation
  products such as attention scores stay fp32) with 7-bit weights (``reduce_range``):
  on CPUs without VNNI the u8 x s8 kernels saturate their 16-bit sums with 8-bit
  weights, which cost ViT-B-32 its agreement (cos 0.991 instead of 0.9995);
- ``tokenizer.json``: the model's BPE for the torch-free tokenizer;
- ``rover-clip.json``: model name, weights id, input spec and the agreement measured
  right after export on a fixed probe batch.

Imports torch (through open_clip): never imported by the ONNX Runtime backend.
"""

from __future__ import annotations

import json
import logging
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import onnxruntime as ort
import torch
from onnxruntime.quantization import QuantType, quantize_dynamic

from rover_fw.perception.encoders.base import EncoderError
from rover_fw.perception.encoders.open_clip_loader import LoadedModel, load_open_clip
from rover_fw.perception.encoders.ort_backend import METADATA, tower_file
from rover_fw.perception.encoders.tokenizer import tokenizer_from_open_clip

log = logging.getLogger(__name__)

FORMAT = 1
TOWERS = ("visual", "text")
PROBE_TEXTS = ("a photo of a clear floor", "a cluttered messy space", "a brown teddy bear")


class _Visual(torch.nn.Module):
    def __init__(self, model: Any) -> None:
        super().__init__()
        self.model = model

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        return self.model.encode_image(image, normalize=True)


class _Text(torch.nn.Module):
    def __init__(self, model: Any) -> None:
        super().__init__()
        self.model = model

    def forward(self, tokens: torch.Tensor) -> torch.Tensor:
        return self.model.encode_text(tokens, normalize=True)


@dataclass
class ExportReport:
    """What was written and how well each ONNX tower agrees with torch (min cosine)."""

    out_dir: Path
    files: list[str] = field(default_factory=list)
    agreement: dict[str, float] = field(default_factory=dict)
    seconds: float = 0.0


def probe_images(size: tuple[int, int], n: int = 6, seed: int = 0) -> np.ndarray:
    """A fixed smooth-image batch (normalised units) for the agreement check."""
    rng = np.random.default_rng(seed)
    h, w = size
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    out = np.empty((n, 3, h, w), dtype=np.float32)
    for i in range(n):
        for c in range(3):
            fx, fy = rng.uniform(0.01, 0.1, 2).tolist()
            ph = float(rng.uniform(0, 6.3))
            out[i, c] = 1.5 * np.sin(xx * fx + ph) * np.cos(yy * fy - ph)
    return out + rng.normal(0, 0.3, out.shape).astype(np.float32)


def _export(module: torch.nn.Module, sample: torch.Tensor, name: str, path: Path) -> None:
    # Traced with autograd on: under no_grad torch takes its fused attention fast path
    # (aten::_native_multi_head_attention), which has no ONNX symbolic.
    with warnings.catch_warnings(), torch.enable_grad():
        warnings.simplefilter("ignore")  # TorchScript-exporter deprecation and tracer notes
        torch.onnx.export(
            module,
            (sample,),
            str(path),
            input_names=[name],
            output_names=["embedding"],
            dynamic_axes={name: {0: "batch"}, "embedding": {0: "batch"}},
            opset_version=17,
            dynamo=False,
        )


def quantize_int8(src: Path, dst: Path) -> None:
    """Dynamic int8 of the weight MatMuls/Gemms (see the module docstring for why these options)."""
    root = logging.getLogger()  # quantize_dynamic logs a pre-processing hint on the root logger
    was, root.disabled = root.disabled, True
    try:
        quantize_dynamic(
            str(src),
            str(dst),
            weight_type=QuantType.QInt8,
            op_types_to_quantize=["MatMul", "Gemm"],
            reduce_range=True,
            extra_options={"MatMulConstBOnly": True},
        )
    finally:
        root.disabled = was


def _min_cos(a: np.ndarray, b: np.ndarray) -> float:
    a = a / np.linalg.norm(a, axis=1, keepdims=True)
    b = b / np.linalg.norm(b, axis=1, keepdims=True)
    return float((a * b).sum(axis=1).min())


def export_loaded(loaded: LoadedModel, out_dir: Path, int8: bool = True) -> ExportReport:
    """Write the export directory for an already loaded model."""
    start = time.perf_counter()
    try:  # refuse before the slow part
        tokenizer = tokenizer_from_open_clip(loaded.tokenizer)
    except ValueError as exc:
        raise EncoderError(f"{loaded.info.name}: {exc}") from None
    out_dir.mkdir(parents=True, exist_ok=True)
    info, model = loaded.info, loaded.model.float().cpu().eval()
    report = ExportReport(out_dir)
    images = probe_images(info.input.size)
    tokens = loaded.tokenizer(list(PROBE_TEXTS))
    with torch.no_grad():
        ref = {
            "visual": model.encode_image(torch.from_numpy(images), normalize=True).numpy(),
            "text": model.encode_text(tokens, normalize=True).numpy(),
        }
    feeds = {"visual": ("image", images), "text": ("tokens", tokens.numpy().astype(np.int64))}
    _export(
        _Visual(model),
        torch.from_numpy(images[:2]),
        "image",
        out_dir / tower_file("visual", "fp32"),
    )
    _export(_Text(model), tokens[:2], "tokens", out_dir / tower_file("text", "fp32"))
    precisions = ["fp32"] + (["int8"] if int8 else [])
    for tower in TOWERS:
        if int8:
            quantize_int8(out_dir / tower_file(tower, "fp32"), out_dir / tower_file(tower, "int8"))
        for precision in precisions:
            name = tower_file(tower, precision)
            session = ort.InferenceSession(str(out_dir / name), providers=["CPUExecutionProvider"])
            input_name, data = feeds[tower]
            got = session.run(None, {input_name: data})[0]
            report.agreement[f"{tower}/{precision}"] = _min_cos(got, ref[tower])
            report.files.append(name)
    tokenizer.save(str(out_dir / "tokenizer.json"))
    report.files.append("tokenizer.json")
    meta = {
        "format": FORMAT,
        "model": info.name,
        "weights_id": info.weights_id,
        "embed_dim": info.embed_dim,
        "context_length": info.context_length,
        "input": {
            "size": list(info.input.size),
            "mean": list(info.input.mean),
            "std": list(info.input.std),
            "resize_mode": info.input.resize_mode,
        },
        "precisions": precisions,
        "agreement_min_cos": report.agreement,
        "exported_with": {"torch": torch.__version__, "onnxruntime": ort.__version__},
    }
    (out_dir / METADATA).write_text(json.dumps(meta, indent=2) + "\n", encoding="utf-8")
    report.files.append(METADATA)
    report.seconds = time.perf_counter() - start
    return report


def export_model(
    model: str,
    out_dir: str | Path,
    *,
    pretrained: str | None = None,
    weights: str | None = None,
    model_config_file: str | None = None,
    int8: bool = True,
) -> ExportReport:
    """Load ``model`` through the torch backend's loader and export it to ``out_dir``."""
    loaded = load_open_clip(model, pretrained, weights, model_config_file)
    return export_loaded(loaded, Path(out_dir).expanduser(), int8=int8)
