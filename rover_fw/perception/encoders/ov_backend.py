"""OpenVINO's CPU plugin on the towers of ``rover-fw model export`` (no torch, no ONNX Runtime).

OpenVINO reads the ONNX files directly. Precisions:

- ``fp32``: the fp32 graph with ``INFERENCE_PRECISION_HINT f32``. The plugin's own
  default on a CPU with bf16 (AMX, AVX512-BF16) is bf16, so fp32 must be asked for;
- ``bf16``: the same graph computed in bf16 (AMX tiles where present); refused on a
  CPU without bf16, where the plugin would silently run fp32;
- ``int8-static``: the QDQ graph (``visual.int8-static.onnx``), which the plugin runs
  as int8 (VNNI/AMX); dynamic int8 (MatMulInteger) has no fast path here (1.3 s for
  ViT-B-32 on 6 tiles against 0.11 s for the QDQ graph, measured on this machine).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import openvino as ov
import openvino.properties as props
import openvino.properties.hint as hints

from rover_fw.perception.encoders.base import EncoderError
from rover_fw.perception.encoders.exported import ExportedEncoder, Tower


def has_bf16(core: ov.Core) -> bool:
    return "BF16" in core.get_property("CPU", props.device.capabilities)


class OpenVinoEncoder(ExportedEncoder):
    """Exported visual and text towers compiled by OpenVINO for the CPU."""

    backend = "openvino"
    precisions = ("fp32", "bf16", "int8-static")
    graph_of = {"bf16": "fp32"}  # noqa: RUF012 - read-only class table

    def _setup(self, device: str) -> None:
        if device == "cuda":
            raise EncoderError("OpenVINO runs on the CPU here; for CUDA use encoder onnx or torch")
        self.core = ov.Core()
        if self.precision == "bf16" and not has_bf16(self.core):
            raise EncoderError("OpenVINO bf16 needs a CPU with AVX512-BF16 or AMX; use fp32")

    def _compile(self, path: Path, tower: str, precision: str) -> Tower:
        config = {
            hints.performance_mode: hints.PerformanceMode.LATENCY,
            hints.inference_precision: ov.Type.bf16 if precision == "bf16" else ov.Type.f32,
            props.num_streams: 1,
            props.inference_num_threads: self.threads or 0,  # 0: the plugin's choice (all cores)
        }
        request = self.core.compile_model(self.core.read_model(path), "CPU", config)
        infer = request.create_infer_request()

        def run(x: np.ndarray) -> np.ndarray:
            # share_inputs: the batch is read in place; the output is copied by unit_rows
            return infer.infer({0: x}, share_inputs=True)[0]

        return run
