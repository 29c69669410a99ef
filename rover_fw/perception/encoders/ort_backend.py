"""ONNX Runtime on towers written by ``rover-fw model export`` (no torch at all).

Execution providers are taken in the order TensorRT, CUDA, CPU from those this
onnxruntime build offers; ``device: cpu`` pins CPU. Dynamic-int8 towers are not
TensorRT graphs (TensorRT wants QDQ), so dynamic int8 skips TensorRT; static int8
(QDQ) and fp16 may use it.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import onnxruntime as ort

from rover_fw.perception.encoders.base import EncoderError
from rover_fw.perception.encoders.exported import (
    METADATA,
    ExportedEncoder,
    Tower,
    read_metadata,
    tower_file,
)

__all__ = ["METADATA", "OrtEncoder", "pick_providers", "read_metadata", "tower_file"]

GPU_PROVIDERS = ("TensorrtExecutionProvider", "CUDAExecutionProvider")
#: TensorRT engines take minutes to build: kept across starts
TENSORRT_CACHE = Path("~/.cache/rover-fw/tensorrt")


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


def provider_options(providers: Sequence[str], precision: str) -> list[Any]:
    """Providers with their options: TensorRT builds fp16 / int8 engines for those precisions
    and caches them (``TENSORRT_CACHE``); the others take ONNX Runtime's defaults."""
    out: list[Any] = []
    for name in providers:
        if name == "TensorrtExecutionProvider":
            cache = TENSORRT_CACHE.expanduser()
            out.append(
                (
                    name,
                    {
                        "trt_fp16_enable": precision == "fp16",
                        "trt_int8_enable": precision == "int8-static",
                        "trt_engine_cache_enable": True,
                        "trt_engine_cache_path": str(cache),
                    },
                )
            )
        else:
            out.append(name)
    return out


def session_options(threads: int | None, precision: str, *, cpu: bool) -> ort.SessionOptions:
    """Session options for the pipeline's encoder stage."""
    options = ort.SessionOptions()
    # fp16 on the CPU provider (a check, not a rover setting): ORT_ENABLE_ALL's fused fp16
    # kernels crashed (SIGSEGV) on this AVX-512-FP16 CPU with onnxruntime 1.32; basic runs it.
    full = not (cpu and precision == "fp16")
    options.graph_optimization_level = (
        ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        if full
        else ort.GraphOptimizationLevel.ORT_ENABLE_BASIC
    )
    options.log_severity_level = 3
    # No busy-waiting worker threads: the pipeline's other stages (slicer, middlewares,
    # decision) share these cores, and spinning threads starve them (measured here:
    # fp32 6 tiles 0.89 s spinning vs 0.62 s not, with the cores contended).
    options.add_session_config_entry("session.intra_op.allow_spinning", "0")
    options.inter_op_num_threads = 1  # the towers are one chain of ops: no parallel branches
    if threads:
        options.intra_op_num_threads = threads
    return options


class OrtEncoder(ExportedEncoder):
    """Exported visual and text towers run by ONNX Runtime."""

    backend = "onnx"
    precisions = ("fp32", "fp16", "int8", "int8-static")

    def _setup(self, device: str) -> None:
        self.providers = pick_providers(device, self.precision)
        self._sessions: dict[str, ort.InferenceSession] = {}

    def _compile(self, path: Path, tower: str, precision: str) -> Tower:
        cpu = self.providers == ["CPUExecutionProvider"]
        session = ort.InferenceSession(
            str(path),
            session_options(self.threads, precision, cpu=cpu),
            providers=provider_options(self.providers, precision),
        )
        self._sessions[tower] = session
        name = session.get_inputs()[0].name

        def run(x: np.ndarray) -> np.ndarray:
            return session.run(None, {name: x})[0]

        return run

    @property
    def provider(self) -> str:
        return self._sessions["visual"].get_providers()[0]

    @property
    def runs_on(self) -> str:
        return self.provider
