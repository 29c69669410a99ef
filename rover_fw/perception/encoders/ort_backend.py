"""ONNX Runtime on towers written by ``rover-fw model export`` (no torch at all).

Execution providers are taken in the order TensorRT, CUDA, CPU from those this
onnxruntime build offers; ``device: cpu`` pins CPU. Dynamic-int8 towers are not
TensorRT graphs (TensorRT wants QDQ), so int8 skips TensorRT.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import onnxruntime as ort

from hal.tiles import InputSpec, ResizeMode
from rover_fw.perception.encoders.base import (
    Encoder,
    EncoderError,
    ModelInfo,
    WeightsError,
    unit_rows,
)
from rover_fw.perception.encoders.tokenizer import ClipTokenizer

log = logging.getLogger(__name__)

METADATA = "rover-clip.json"  # written by rover_fw.perception.encoders.export
GPU_PROVIDERS = ("TensorrtExecutionProvider", "CUDAExecutionProvider")


def tower_file(tower: str, precision: str) -> str:
    return f"{tower}.onnx" if precision == "fp32" else f"{tower}.{precision}.onnx"


def pick_providers(
    device: str, precision: str, available: Sequence[str] | None = None
) -> list[str]:
    """Execution providers for ``device`` in preference order, CPU always last."""
    have = list(ort.get_available_providers() if available is None else available)
    if device == "cpu":
        return ["CPUExecutionProvider"]
    wanted = [p for p in GPU_PROVIDERS if p in have]
    if precision == "int8":
        wanted = [p for p in wanted if p != "TensorrtExecutionProvider"]
    if device == "cuda" and not wanted:
        raise EncoderError(
            f"device cuda requested but onnxruntime offers no GPU provider (has: {', '.join(have)})"
        )
    if device not in ("cuda", "auto"):
        raise EncoderError(f"device {device!r} is not cpu, cuda or auto")
    return [*wanted, "CPUExecutionProvider"]


def read_metadata(model_dir: Path, model: str | None) -> dict[str, Any]:
    """The export's metadata, checked against the configured model name."""
    expected = f"an export of {model}" if model else "an export"
    if not model_dir.is_dir():
        raise WeightsError(
            f"{model_dir}: no such ONNX model directory (expected {expected} by "
            "`rover-fw model export`)"
        )
    path = model_dir / METADATA
    try:
        meta = json.loads(path.read_text(encoding="utf-8"))
        if not isinstance(meta, dict):
            raise ValueError("not a JSON object")
        for key in ("model", "weights_id", "embed_dim", "context_length", "input"):
            if key not in meta:
                raise ValueError(f"missing key {key!r}")
    except FileNotFoundError:
        raise WeightsError(f"{path}: missing (is {model_dir} {expected}?)") from None
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise WeightsError(f"{path}: unreadable export metadata: {exc}") from None
    if model is not None and meta["model"] != model:
        raise WeightsError(f"{model_dir}: holds an export of {meta['model']}, expected {model}")
    return meta


class OrtEncoder(Encoder):
    """Exported visual and text towers run by ONNX Runtime."""

    def __init__(
        self,
        model_dir: str | Path,
        *,
        model: str | None = None,
        precision: str = "fp32",
        device: str = "auto",
        resize_mode: ResizeMode | None = None,
        threads: int | None = None,
        text_precision: str = "fp32",
    ) -> None:
        for what, value in (("precision", precision), ("text_precision", text_precision)):
            if value not in ("fp32", "int8"):
                raise EncoderError(f"ONNX Runtime {what} must be fp32 or int8, got {value!r}")
        self.model_dir = Path(model_dir).expanduser()
        meta = read_metadata(self.model_dir, model)
        self.providers = pick_providers(device, precision)
        spec_meta = meta["input"]
        self.info = ModelInfo(
            name=str(meta["model"]),
            weights_id=str(meta["weights_id"]),
            embed_dim=int(meta["embed_dim"]),
            input=InputSpec(
                size=(int(spec_meta["size"][0]), int(spec_meta["size"][1])),
                mean=tuple(float(v) for v in spec_meta["mean"]),
                std=tuple(float(v) for v in spec_meta["std"]),
                resize_mode=resize_mode or spec_meta.get("resize_mode", "shortest"),
            ),
            context_length=int(meta["context_length"]),
        )
        self.precision = precision
        # Text is encoded once per prompt and cached, so its tower stays fp32 by default
        # even when the image tower, which runs every frame, is int8.
        self.text_precision = text_precision
        options = ort.SessionOptions()
        options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        options.log_severity_level = 3
        # No busy-waiting worker threads: the pipeline's other stages (slicer, middlewares,
        # decision) share these cores, and spinning threads starve them (measured here:
        # fp32 6 tiles 0.89 s spinning vs 0.62 s not, with the cores contended).
        options.add_session_config_entry("session.intra_op.allow_spinning", "0")
        if threads:
            options.intra_op_num_threads = threads
        self._options = options
        self.visual = self._session("visual")
        self._text: ort.InferenceSession | None = None  # built on the first cache miss
        self._tokenizer: ClipTokenizer | None = None
        log.info("ONNX Runtime %s (%s) on %s", self.model_id, precision, self.providers[0])

    def _session(self, tower: str) -> ort.InferenceSession:
        precision = self.precision if tower == "visual" else self.text_precision
        path = self.model_dir / tower_file(tower, precision)
        expected = f"the {tower} tower of {self.info.name} ({precision})"
        if not path.is_file():
            hint = " (export with int8 enabled)" if precision == "int8" else ""
            raise WeightsError(f"{path}: missing, expected {expected}{hint}")
        try:
            return ort.InferenceSession(str(path), self._options, providers=self.providers)
        except Exception as exc:  # onnxruntime raises its own pybind exception types
            detail = " ".join(str(exc).split())[:300]
            raise WeightsError(
                f"{path}: not a usable ONNX model for {expected}: {detail}"
            ) from None

    @property
    def provider(self) -> str:
        return self.visual.get_providers()[0]

    def encode_images(self, batch: np.ndarray) -> np.ndarray:
        out = self.visual.run(None, {"image": self.check_batch(batch)})[0]
        return unit_rows(out)

    def encode_texts(self, texts: Sequence[str]) -> np.ndarray:
        if not texts:
            return np.zeros((0, self.embed_dim), dtype=np.float32)
        if self._text is None:
            tok_path = self.model_dir / "tokenizer.json"
            try:
                self._tokenizer = ClipTokenizer.from_file(tok_path, self.info.context_length)
            except Exception as exc:  # tokenizers raises plain Exception for bad files
                raise WeightsError(
                    f"{tok_path}: unusable tokenizer for {self.info.name}: {exc}"
                ) from None
            self._text = self._session("text")
        assert self._tokenizer is not None
        out = self._text.run(None, {"tokens": self._tokenizer(list(texts))})[0]
        return unit_rows(out)
