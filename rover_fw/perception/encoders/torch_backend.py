"""open_clip in torch: CPU in fp32, or CUDA in fp32/fp16."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from hal.tiles import ResizeMode
from rover_fw.perception.encoders.base import Encoder, EncoderError, unit_rows
from rover_fw.perception.encoders.open_clip_loader import load_open_clip


def pick_device(device: str) -> torch.device:
    """``auto`` -> CUDA when torch sees a GPU, else CPU; ``cuda`` without one is an error."""
    if device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if device == "cuda" and not torch.cuda.is_available():
        raise EncoderError("device cuda requested but torch sees no CUDA GPU")
    if device not in ("cpu", "cuda"):
        raise EncoderError(f"device {device!r} is not cpu, cuda or auto")
    return torch.device(device)


class TorchEncoder(Encoder):
    """The reference backend: open_clip's own model, as trained."""

    def __init__(
        self,
        model: str = "ViT-B-32",
        *,
        pretrained: str | None = None,
        weights: str | None = None,
        model_config_file: str | None = None,
        device: str = "auto",
        precision: str = "fp32",
        resize_mode: ResizeMode | None = None,
        threads: int | None = None,
    ) -> None:
        if threads is not None:
            # Process-wide in torch. With both cores contended, torch's OpenMP workers
            # spin: ViT-B-32 on 6 tiles took 2.2 s with 2 threads and 0.76 s with 1 here.
            torch.set_num_threads(threads)
        self.device = pick_device(device)
        if precision == "int8":
            raise EncoderError("int8 runs on ONNX Runtime only (pipeline.encoder: onnx)")
        if precision == "fp16" and self.device.type != "cuda":
            raise EncoderError("fp16 needs CUDA; on CPU use fp32 (or int8 with ONNX Runtime)")
        if precision not in ("fp32", "fp16"):
            raise EncoderError(f"precision {precision!r} is not fp32 or fp16")
        loaded = load_open_clip(model, pretrained, weights, model_config_file, resize_mode)
        self.dtype = torch.float16 if precision == "fp16" else torch.float32
        self.model = loaded.model.to(self.device, self.dtype)
        self.tokenizer = loaded.tokenizer
        self.info = loaded.info
        self.precision = precision
        self.text_precision = precision

    @property
    def runs_on(self) -> str:
        return str(self.device)

    def encode_images(self, batch: np.ndarray) -> np.ndarray:
        x = torch.from_numpy(self.check_batch(batch)).to(self.device, self.dtype)
        with torch.inference_mode():
            out = self.model.encode_image(x, normalize=True)
        return unit_rows(out.float().cpu().numpy())

    def encode_texts(self, texts: Sequence[str]) -> np.ndarray:
        if not texts:
            return np.zeros((0, self.embed_dim), dtype=np.float32)
        tokens = self.tokenizer(list(texts)).to(self.device)
        with torch.inference_mode():
            out = self.model.encode_text(tokens, normalize=True)
        return unit_rows(out.float().cpu().numpy())
