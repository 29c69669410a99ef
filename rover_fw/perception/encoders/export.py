"""``rover-fw model export``: open_clip towers -> ONNX (fp32, fp16, int8) + tokenizer.

The export directory is what an ONNX Runtime or OpenVINO rover loads (``pipeline.weights``):

- ``visual.onnx`` / ``text.onnx``: fp32 towers returning unit embeddings,
  dynamic batch axis (TorchScript-based exporter, opset 17);
- ``visual.int8.onnx`` / ``text.int8.onnx``: ``onnxruntime.quantization.quantize_dynamic``
  of the MatMul/Gemm weights only (``MatMulConstBOnly``: activation x activation
  products such as attention scores stay fp32) with 7-bit weights (``reduce_range``):
  on CPUs without VNNI the u8 x s8 kernels saturate their 16-bit sums with 8-bit
  weights, which cost ViT-B-32 its agreement (cos 0.991 instead of 0.9995);
- ``visual.int8-static.onnx``: static int8 in QDQ form (u8 activations calibrated on
  synthetic frames, per-channel s8 weights of every MatMul, Gemm and Conv): the int8
  graph OpenVINO runs on VNNI/AMX, and ONNX Runtime fuses into QLinear kernels;
- ``visual.fp16.onnx``: fp16 weights and arithmetic, fp32 input/output, for GPUs;
- ``probe.npz``: torch fp32's embeddings of the 24 probe tiles (``probe.py``), against
  which a rover checks each variant on its own CPU (``pipeline.encoder: auto``);
- ``tokenizer.json``: the model's BPE for the torch-free tokenizer;
- ``rover-clip.json``: model name, weights id, input spec and the agreement of each
  tower measured right after export (image towers on the probe tiles).

Imports torch (through open_clip): never imported by the ONNX Runtime backend.
"""

from __future__ import annotations

import json
import logging
import time
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import onnx
import onnxruntime as ort
import torch
from onnxruntime.quantization import (
    CalibrationDataReader,
    QuantFormat,
    QuantType,
    quantize_dynamic,
    quantize_static,
)
from onnxruntime.transformers.float16 import convert_float_to_float16

from rover_fw.perception.encoders.base import EncoderError
from rover_fw.perception.encoders.exported import METADATA, tower_file
from rover_fw.perception.encoders.open_clip_loader import LoadedModel, load_open_clip
from rover_fw.perception.encoders.ort_backend import session_options
from rover_fw.perception.encoders.probe import (
    CALIBRATION_SEEDS,
    REFERENCE_FILE,
    min_cosine,
    probe_batches,
    save_reference,
)
from rover_fw.perception.encoders.tokenizer import tokenizer_from_open_clip

log = logging.getLogger(__name__)

FORMAT = 1
TOWERS = ("visual", "text")
#: image-tower variants an export holds beside fp32, and the text tower's
IMAGE_VARIANTS = ("int8", "int8-static", "fp16")
TEXT_VARIANTS = ("int8",)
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


@contextmanager
def _root_logger_off() -> Iterator[None]:
    """The quantisers log a pre-processing hint on the root logger: not for our users."""
    root = logging.getLogger()
    was, root.disabled = root.disabled, True
    try:
        yield
    finally:
        root.disabled = was


def quantize_int8(src: Path, dst: Path) -> None:
    """Dynamic int8 of the weight MatMuls/Gemms (see the module docstring for why these options)."""
    with _root_logger_off():
        quantize_dynamic(
            str(src),
            str(dst),
            weight_type=QuantType.QInt8,
            op_types_to_quantize=["MatMul", "Gemm"],
            reduce_range=True,
            extra_options={"MatMulConstBOnly": True},
        )


class _Frames(CalibrationDataReader):
    """The calibration tiles, one 6-tile batch at a time, as quantize_static reads them."""

    def __init__(self, batches: list[np.ndarray]) -> None:
        self._batches = iter(batches)

    def get_next(self) -> dict[str, np.ndarray] | None:
        batch = next(self._batches, None)
        return None if batch is None else {"image": batch}


def quantize_int8_static(src: Path, dst: Path, calibration: list[np.ndarray]) -> None:
    """Static QDQ int8 of the image tower (u8 activations, per-channel s8 weights).

    QDQ, not QOperator: OpenVINO's int8 path reads QuantizeLinear/DequantizeLinear
    pairs, and ONNX Runtime fuses them into the same QLinear kernels QOperator names
    (measured here: same agreement, QDQ no slower). Attention products are quantised
    too: OpenVINO ran ViT-B-32 fastest so, at cos 0.99967 against torch.
    """
    with _root_logger_off():
        quantize_static(
            str(src),
            str(dst),
            _Frames(calibration),
            quant_format=QuantFormat.QDQ,
            activation_type=QuantType.QUInt8,
            weight_type=QuantType.QInt8,
            per_channel=True,
            op_types_to_quantize=["MatMul", "Gemm", "Conv"],
        )


def convert_fp16(src: Path, dst: Path) -> None:
    """fp16 weights and arithmetic with fp32 input and output (the pipeline's batch is fp32)."""
    onnx.save(convert_float_to_float16(onnx.load(str(src)), keep_io_types=True), str(dst))


def _write_variant(
    out_dir: Path, tower: str, precision: str, calibration: list[np.ndarray]
) -> None:
    src, dst = out_dir / tower_file(tower, "fp32"), out_dir / tower_file(tower, precision)
    if precision == "int8":
        quantize_int8(src, dst)
    elif precision == "int8-static":
        quantize_int8_static(src, dst, calibration)
    else:
        convert_fp16(src, dst)


def _run_cpu(path: Path, precision: str, name: str, batches: list[np.ndarray]) -> np.ndarray:
    session = ort.InferenceSession(
        str(path), session_options(None, precision, cpu=True), providers=["CPUExecutionProvider"]
    )
    return np.concatenate([session.run(None, {name: b})[0] for b in batches])


def export_loaded(loaded: LoadedModel, out_dir: Path, int8: bool = True) -> ExportReport:
    """Write the export directory for an already loaded model (``int8``: the int8 variants)."""
    start = time.perf_counter()
    try:  # refuse before the slow part
        tokenizer = tokenizer_from_open_clip(loaded.tokenizer)
    except ValueError as exc:
        raise EncoderError(f"{loaded.info.name}: {exc}") from None
    out_dir.mkdir(parents=True, exist_ok=True)
    info, model = loaded.info, loaded.model.float().cpu().eval()
    report = ExportReport(out_dir)
    probe = probe_batches(info.input)
    tokens = loaded.tokenizer(list(PROBE_TEXTS))
    with torch.no_grad():
        ref = {
            "visual": np.concatenate(
                [model.encode_image(torch.from_numpy(b), normalize=True).numpy() for b in probe]
            ),
            "text": model.encode_text(tokens, normalize=True).numpy(),
        }
    feeds = {"visual": ("image", probe), "text": ("tokens", [tokens.numpy().astype(np.int64)])}
    _export(
        _Visual(model),
        torch.from_numpy(probe[0][:2]),
        "image",
        out_dir / tower_file("visual", "fp32"),
    )
    _export(_Text(model), tokens[:2], "tokens", out_dir / tower_file("text", "fp32"))
    variants = {
        "visual": ("fp32", *[p for p in IMAGE_VARIANTS if int8 or not p.startswith("int8")]),
        "text": ("fp32", *(TEXT_VARIANTS if int8 else ())),
    }
    calibration = probe_batches(info.input, CALIBRATION_SEEDS) if int8 else []
    for tower in TOWERS:
        input_name, batches = feeds[tower]
        for precision in variants[tower]:
            if precision != "fp32":
                _write_variant(out_dir, tower, precision, calibration)
            name = tower_file(tower, precision)
            got = _run_cpu(out_dir / name, precision, input_name, batches)
            report.agreement[f"{tower}/{precision}"] = min_cosine(got, ref[tower])
            report.files.append(name)
    save_reference(out_dir / REFERENCE_FILE, ref["visual"])
    report.files.append(REFERENCE_FILE)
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
        "precisions": list(variants["visual"]),
        "text_precisions": list(variants["text"]),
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
