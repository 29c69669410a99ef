"""The one interface every vision-language encoder backend implements.

Backends (open_clip in torch, ONNX Runtime on exported towers) differ in how they
run; the rest of the pipeline sees only unit vectors and a stable id of the model
and its weights, which keys the on-disk text-embedding cache.
"""

from __future__ import annotations

import hashlib
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hal.tiles import InputSpec


class EncoderError(RuntimeError):
    """An encoder that cannot be built or run as configured."""


class WeightsError(EncoderError):
    """Missing or unusable weights; the message names the path and the model expected."""


@dataclass(frozen=True)
class ModelInfo:
    """What the rest of the pipeline needs to know about a loaded model."""

    name: str  # open_clip architecture name, e.g. ViT-B-32
    weights_id: str  # sha256 of the checkpoint file (a --weights file or the hub-cache file)
    embed_dim: int
    input: InputSpec
    context_length: int = 77

    @property
    def model_id(self) -> str:
        return f"{self.name}@{self.weights_id}"


def unit_rows(x: np.ndarray) -> np.ndarray:
    """Rows scaled to unit length in float32 (backends in fp16/int8 drift off the sphere)."""
    x = np.asarray(x, dtype=np.float32)
    norm = np.linalg.norm(x, axis=1, keepdims=True)
    return x / np.maximum(norm, 1e-12)


def file_sha256(path: Path) -> str:
    """Hex sha256 of a weights file: the part of the cache key that changes with the weights."""
    with path.open("rb") as fh:
        return hashlib.file_digest(fh, "sha256").hexdigest()


class Encoder(ABC):
    """Images and texts to N x D float32 unit vectors in one joint embedding space."""

    info: ModelInfo
    #: numeric variant of the image tower ("fp32", "fp16", "int8")
    precision: str = "fp32"
    #: numeric variant of the text tower: part of the text-cache key
    text_precision: str = "fp32"
    #: how ``pipeline.encoder/precision: auto`` came to this one (None: configured as is)
    chosen_by: str | None = None

    @property
    def input_spec(self) -> InputSpec:
        return self.info.input

    @property
    def embed_dim(self) -> int:
        return self.info.embed_dim

    @property
    def model_id(self) -> str:
        """Stable id of architecture + weights."""
        return self.info.model_id

    @property
    def cache_id(self) -> str:
        """Key of this encoder's text embeddings: model, weights and text-tower precision.

        fp32 torch and fp32 ONNX Runtime share one (they agree to cos >= 0.9999).
        """
        return f"{self.info.model_id}/{self.text_precision}"

    @abstractmethod
    def encode_images(self, batch: np.ndarray) -> np.ndarray:
        """N x 3 x H x W normalised float32 batch -> N x D unit vectors."""

    @abstractmethod
    def encode_texts(self, texts: Sequence[str]) -> np.ndarray:
        """M prompts -> M x D unit vectors."""

    def describe(self) -> str:
        """One line for logs, the mission report and ``rover-fw bench``."""
        line = (
            f"{type(self).__name__}({self.model_id}, {self.precision}, "
            f"text {self.text_precision}) on {self.runs_on}"
        )
        return f"{line}; {self.chosen_by}" if self.chosen_by else line

    @property
    def runs_on(self) -> str:
        """The device or execution provider that runs the image tower."""
        return "CPU"

    def check_batch(self, batch: np.ndarray) -> np.ndarray:
        """The batch as contiguous float32, or an error naming the expected shape."""
        h, w = self.info.input.size
        if batch.ndim != 4 or batch.shape[1:] != (3, h, w):
            raise EncoderError(f"image batch must be N x 3 x {h} x {w}, got {batch.shape}")
        return np.ascontiguousarray(batch, dtype=np.float32)
